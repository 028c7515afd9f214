"""Actor and critic builders for SAC and DDPG: plain MLPs with explicit sizes, as TorchRL modules.

The builders return the modules :class:`torchrl.objectives.SACLoss` and
:class:`torchrl.objectives.DDPGLoss` expect:

* the SAC actor reads ``observation`` and writes ``loc``, ``scale`` and ``action`` (a
  :class:`~torchrl.modules.TanhNormal` sample squashed into the action bounds);
* the DDPG actor reads ``observation`` and writes a deterministic ``action`` (``tanh`` of the MLP
  output, mapped onto the bounds); :func:`make_ddpg_exploration_policy` adds Gaussian noise to it;
* the critic (both algorithms) reads ``observation`` and ``action`` and writes
  ``state_action_value`` (``[*batch, 1]``).

Every layer is an :class:`torch.nn.Linear` with explicit ``in_features``: shapes fail at build time
and state dicts load before the first forward (no lazy layers).
"""

from __future__ import annotations

from collections.abc import Sequence

from tensordict.nn import (
    InteractionType,
    NormalParamExtractor,
    TensorDictModule,
    TensorDictSequential,
)
from torch import nn
from torchrl.data import TensorSpec
from torchrl.modules import (
    MLP,
    AdditiveGaussianModule,
    ProbabilisticActor,
    TanhModule,
    TanhNormal,
    ValueOperator,
)

from torchrl_cvae.utils.precision import float32_outputs

__all__ = [
    "make_ddpg_actor",
    "make_ddpg_exploration_policy",
    "make_sac_actor",
    "make_sac_qvalue",
]


def _check_action_spec(action_spec: TensorSpec) -> int:
    if len(action_spec.shape) != 1:
        raise ValueError(
            f"action_spec must have shape [action_dim], got {tuple(action_spec.shape)}."
        )
    return action_spec.shape[-1]


def make_sac_actor(
    observation_dim: int,
    action_spec: TensorSpec,
    *,
    num_cells: Sequence[int] = (256, 256),
    activation_class: type[nn.Module] = nn.ReLU,
    scale_lb: float = 1e-4,
) -> ProbabilisticActor:
    """Build a squashed-Gaussian SAC policy ``observation -> action``.

    An MLP maps the observation to ``2 * action_dim`` numbers, split into ``loc`` and a positive
    ``scale`` (``softplus(x + bias) + scale_lb``, with the bias chosen so that a zero input gives a
    scale of 1). The action is ``tanh`` of a Normal sample, affinely mapped onto the spec's
    ``[low, high]``. Under the default ``RANDOM`` interaction type the actor samples; under
    ``set_exploration_type(ExplorationType.DETERMINISTIC)`` it returns the squashed mean
    ``tanh(loc)`` (rescaled to the bounds), which is what evaluation should use.

    Args:
        observation_dim: size of the (flat) observation.
        action_spec: a bounded continuous spec of shape ``[action_dim]``; its ``low``/``high`` set
            the squashing range.

    Keyword Args:
        num_cells: hidden layer widths. Default: ``(256, 256)``.
        activation_class: hidden activation. Default: :class:`torch.nn.ReLU`.
        scale_lb: lower bound of the Normal scale. Default: ``1e-4``.

    Returns:
        A :class:`~torchrl.modules.ProbabilisticActor` writing ``loc``, ``scale`` and ``action``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> spec = Bounded(-2.0, 2.0, shape=(3,))
        >>> actor = make_sac_actor(5, spec, num_cells=(16, 16))
        >>> td = actor(TensorDict(observation=torch.randn(4, 5), batch_size=[4]))
        >>> td["action"].shape, bool((td["action"].abs() <= 2).all())
        (torch.Size([4, 3]), True)
    """
    if observation_dim <= 0:
        raise ValueError(f"observation_dim must be positive, got {observation_dim}.")
    action_dim = _check_action_spec(action_spec)
    net = nn.Sequential(
        float32_outputs(  # loc, scale and log-probabilities in float32 under bf16 autocast
            MLP(
                in_features=observation_dim,
                out_features=2 * action_dim,
                num_cells=list(num_cells),
                activation_class=activation_class,
            )
        ),
        NormalParamExtractor(scale_mapping="biased_softplus_1.0", scale_lb=scale_lb),
    )
    module = TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"])
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={
            "low": action_spec.space.low,
            "high": action_spec.space.high,
            "tanh_loc": False,
        },
        default_interaction_type=InteractionType.RANDOM,
        return_log_prob=False,
    )


def make_sac_qvalue(
    observation_dim: int,
    action_dim: int,
    *,
    num_cells: Sequence[int] = (256, 256),
    activation_class: type[nn.Module] = nn.ReLU,
) -> ValueOperator:
    """Build one critic ``(observation, action) -> state_action_value`` (SAC and DDPG).

    The two inputs are concatenated (observation first) and fed to an MLP with one output.
    :class:`~torchrl.objectives.SACLoss` stacks ``num_qvalue_nets`` independently initialised copies
    of its parameters, so one critic module is enough for twin Q;
    :class:`~torchrl.objectives.DDPGLoss` uses it as its single critic.

    Args:
        observation_dim: size of the (flat) observation.
        action_dim: size of the action.

    Keyword Args:
        num_cells: hidden layer widths. Default: ``(256, 256)``.
        activation_class: hidden activation. Default: :class:`torch.nn.ReLU`.

    Returns:
        A :class:`~torchrl.modules.ValueOperator` reading ``observation`` and ``action`` and
        writing ``state_action_value`` of shape ``[*batch, 1]``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> qvalue = make_sac_qvalue(5, 3, num_cells=(16, 16))
        >>> td = TensorDict(observation=torch.randn(4, 5), action=torch.rand(4, 3), batch_size=[4])
        >>> qvalue(td)["state_action_value"].shape
        torch.Size([4, 1])
    """
    if observation_dim <= 0 or action_dim <= 0:
        raise ValueError(
            f"observation_dim and action_dim must be positive, got {observation_dim}, {action_dim}."
        )
    net = float32_outputs(  # Q values and TD targets in float32 under bf16 autocast
        MLP(
            in_features=observation_dim + action_dim,
            out_features=1,
            num_cells=list(num_cells),
            activation_class=activation_class,
        )
    )
    return ValueOperator(net, in_keys=["observation", "action"], out_keys=["state_action_value"])


def make_ddpg_actor(
    observation_dim: int,
    action_spec: TensorSpec,
    *,
    num_cells: Sequence[int] = (256, 256),
    activation_class: type[nn.Module] = nn.ReLU,
) -> TensorDictSequential:
    """Build a deterministic DDPG policy ``observation -> action`` (Lillicrap et al. 2016).

    An MLP maps the observation to ``action_dim`` numbers; a :class:`~torchrl.modules.TanhModule`
    squashes them with ``tanh`` and maps ``[-1, 1]`` affinely onto the spec's ``[low, high]``
    (``low + (high - low) * (tanh(x) + 1) / 2``), so every action is within the bounds. The
    pre-``tanh`` output is an internal key, not returned. There is no noise here: use it as is
    for evaluation, and :func:`make_ddpg_exploration_policy` for data collection.
    ("Continuous control with deep reinforcement learning", arXiv:1509.02971.)

    Args:
        observation_dim: size of the (flat) observation.
        action_spec: a bounded continuous spec of shape ``[action_dim]``.

    Keyword Args:
        num_cells: hidden layer widths. Default: ``(256, 256)``.
        activation_class: hidden activation. Default: :class:`torch.nn.ReLU`.

    Returns:
        A :class:`~tensordict.nn.TensorDictSequential` reading ``observation`` and writing
        ``action``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> spec = Bounded(-2.0, 2.0, shape=(3,))
        >>> actor = make_ddpg_actor(5, spec, num_cells=(16, 16))
        >>> td = actor(TensorDict(observation=torch.randn(4, 5), batch_size=[4]))
        >>> sorted(td.keys()), td["action"].shape, bool((td["action"].abs() <= 2).all())
        (['action', 'observation'], torch.Size([4, 3]), True)
    """
    if observation_dim <= 0:
        raise ValueError(f"observation_dim must be positive, got {observation_dim}.")
    action_dim = _check_action_spec(action_spec)
    net = float32_outputs(
        MLP(
            in_features=observation_dim,
            out_features=action_dim,
            num_cells=list(num_cells),
            activation_class=activation_class,
        )
    )
    return TensorDictSequential(
        TensorDictModule(net, in_keys=["observation"], out_keys=["_action_preactivation"]),
        TanhModule(["_action_preactivation"], ["action"], spec=action_spec),
        selected_out_keys=["action"],
    )


def make_ddpg_exploration_policy(
    actor: TensorDictModule,
    action_spec: TensorSpec,
    *,
    sigma: float = 0.1,
    sigma_end: float | None = None,
    annealing_num_steps: int = 1000,
) -> TensorDictSequential:
    """``actor`` followed by Gaussian exploration noise, relative to the action scale.

    The noise is TorchRL's :class:`~torchrl.modules.AdditiveGaussianModule`: ``action +
    sigma * scale * N(0, 1)`` per dimension, with ``scale = (high - low) / 2``, projected back
    onto the spec's bounds (clamped). ``sigma=0.1`` is the exploration noise of the DDPG
    re-implementation of Fujimoto et al. 2018 (arXiv:1802.09477) and of CleanRL's
    ``ddpg_continuous_action.py``. The noise is only added under the ``RANDOM`` exploration type
    or none (what collectors use); under ``set_exploration_type(ExplorationType.DETERMINISTIC)``
    the policy returns the actor's action. The actor's parameters are shared, not copied.

    Args:
        actor: a deterministic actor writing ``action`` (see :func:`make_ddpg_actor`).
        action_spec: its bounded action spec of shape ``[action_dim]``.

    Keyword Args:
        sigma: noise standard deviation, in units of the action scale. Default: ``0.1``.
        sigma_end: if given, ``sigma`` decays linearly to it over ``annealing_num_steps`` calls
            of ``policy[-1].step()``. Default: ``None`` (constant ``sigma``).
        annealing_num_steps: length of that decay. Default: ``1000``.

    Returns:
        ``TensorDictSequential(actor, noise)``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> spec = Bounded(-1.0, 1.0, shape=(2,))
        >>> actor = make_ddpg_actor(3, spec, num_cells=(8,))
        >>> policy = make_ddpg_exploration_policy(actor, spec, sigma=0.1)
        >>> td = TensorDict(observation=torch.randn(5, 3), batch_size=[5])
        >>> noisy, clean = policy(td.clone())["action"], actor(td.clone())["action"]
        >>> bool((noisy != clean).any()), bool((noisy.abs() <= 1).all())
        (True, True)
    """
    _check_action_spec(action_spec)
    if sigma < 0 or (sigma_end is not None and not 0 <= sigma_end <= sigma):
        raise ValueError(f"need 0 <= sigma_end <= sigma, got sigma={sigma}, sigma_end={sigma_end}.")
    low, high = action_spec.space.low, action_spec.space.high
    noise = AdditiveGaussianModule(
        action_spec,
        sigma_init=float(sigma),
        sigma_end=float(sigma if sigma_end is None else sigma_end),
        annealing_num_steps=annealing_num_steps,
        device=low.device,  # its buffers (sigma, mean, std) next to the actions
    )
    # AdditiveGaussianModule draws sigma * N(mean, std); its std buffer (a scalar 1.0 by default)
    # becomes the per-dimension action scale, so sigma is relative to each dimension's range
    noise.std = ((high - low) / 2).detach().clone()
    return TensorDictSequential(actor, noise)
