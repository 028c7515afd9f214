"""SAC actor and critic builders: plain MLPs with explicit sizes, wrapped as TorchRL modules.

Both builders return the modules :class:`torchrl.objectives.SACLoss` expects:

* the actor reads ``observation`` and writes ``loc``, ``scale`` and ``action`` (a
  :class:`~torchrl.modules.TanhNormal` sample squashed into the action bounds);
* the critic reads ``observation`` and ``action`` and writes ``state_action_value`` (``[*batch, 1]``).

Every layer is an :class:`torch.nn.Linear` with explicit ``in_features``: shapes fail at build time
and state dicts load before the first forward (no lazy layers).
"""

from __future__ import annotations

from collections.abc import Sequence

from tensordict.nn import InteractionType, NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.data import TensorSpec
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator

__all__ = ["make_sac_actor", "make_sac_qvalue"]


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
    if len(action_spec.shape) != 1:
        raise ValueError(
            f"action_spec must have shape [action_dim], got {tuple(action_spec.shape)}."
        )
    action_dim = action_spec.shape[-1]
    net = nn.Sequential(
        MLP(
            in_features=observation_dim,
            out_features=2 * action_dim,
            num_cells=list(num_cells),
            activation_class=activation_class,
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
    """Build one SAC critic ``(observation, action) -> state_action_value``.

    The two inputs are concatenated (observation first) and fed to an MLP with one output.
    :class:`~torchrl.objectives.SACLoss` stacks ``num_qvalue_nets`` independently initialised copies
    of its parameters, so one critic module is enough for twin Q.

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
    net = MLP(
        in_features=observation_dim + action_dim,
        out_features=1,
        num_cells=list(num_cells),
        activation_class=activation_class,
    )
    return ValueOperator(net, in_keys=["observation", "action"], out_keys=["state_action_value"])
