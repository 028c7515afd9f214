"""One SAC gradient step built on TorchRL's :class:`~torchrl.objectives.SACLoss`, made fast on CPU."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import TensorSpec
from torchrl.objectives import SACLoss, SoftUpdate, ValueEstimators

from torchrl_cvae.trainers.guarded_update import GuardedUpdater, check_tau

__all__ = ["FusedCriticSACLoss", "SACUpdater"]

# (critic in-keys, out-key, layers): a layer is the params path of a Linear, or an activation
_MLPPlan = tuple[list, Any, list]


def _stacked_mlp_plan(qvalue_network: TensorDictModule) -> _MLPPlan | None:
    """How to evaluate stacked copies of an MLP critic, or ``None`` if it is not a plain MLP.

    A plain MLP is an ``nn.Sequential`` of biased ``Linear`` layers and parameter-free,
    buffer-free modules (activations), starting with a ``Linear``, with one out-key.
    """
    mlp = getattr(qvalue_network, "module", None)
    if not isinstance(mlp, nn.Sequential) or len(qvalue_network.out_keys) != 1:
        return None
    layers: list[tuple[str, ...] | nn.Module] = []
    for name, child in mlp.named_children():
        if isinstance(child, nn.Linear) and child.bias is not None:
            layers.append(("module", name))
        elif next(child.parameters(), None) is None and next(child.buffers(), None) is None:
            layers.append(child)
        else:
            return None
    if not layers or not isinstance(layers[0], tuple):
        return None
    return list(qvalue_network.in_keys), qvalue_network.out_keys[0], layers


class FusedCriticSACLoss(SACLoss):
    """:class:`~torchrl.objectives.SACLoss` whose stacked critics run as one fused MLP pass.

    ``SACLoss`` evaluates its ``num_qvalue_nets`` critics through ``self._vmap_qnetworkN0(td,
    params)``, with ``params`` stacked along a leading ``[num_qvalue_nets]`` dim; its
    ``_make_vmap`` hook builds that callable (``torch.vmap`` over ``to_module``) in ``__init__``
    and again in :meth:`set_vmap_randomness`. The vmap costs Python time and does not compile
    cleanly (it mutates a pytree registry on every call). For a plain ``Linear``/activation MLP
    critic the same numbers come from one ``addmm`` for the first layer of all critics at once
    (the input is shared), then one ``baddbmm`` per layer: :meth:`_fused_critics`.

    This class overrides ``_vmap_qnetworkN0`` with a *property* (a data descriptor, so it takes
    precedence over instance attributes): its getter returns :meth:`_fused_critics` whenever the
    critic is a plain MLP, and its setter only stores the vmap fallback used for other
    architectures. Whatever assigns the attribute, ``SACLoss._make_vmap`` from
    :meth:`set_vmap_randomness` included, cannot silently undo the fast path.
    Losses, parameters, targets and state-dict keys are those of ``SACLoss``
    (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications", arXiv:1812.05905).

    Examples:
        >>> from torchrl.data import Bounded
        >>> from torchrl_cvae.modules import make_sac_actor, make_sac_qvalue
        >>> spec = Bounded(-1.0, 1.0, shape=(2,))
        >>> loss = FusedCriticSACLoss(make_sac_actor(4, spec, num_cells=(8,)),
        ...                           make_sac_qvalue(4, 2, num_cells=(8,)), action_spec=spec)
        >>> loss.set_vmap_randomness("different")  # rebuilds SACLoss' vmap evaluator
        >>> loss.uses_fused_critics, loss._vmap_qnetworkN0 == loss._fused_critics
        (True, True)
    """

    def _make_vmap(self) -> None:
        # SACLoss.__init__ and set_vmap_randomness() call this hook: the plan is (re)built from
        # the critic module, SACLoss' vmap evaluator is stored as the fallback (property setter)
        self._fused_plan = _stacked_mlp_plan(self.qvalue_network)
        super()._make_vmap()

    @property
    def uses_fused_critics(self) -> bool:
        """Whether the critics run through :meth:`_fused_critics` (else TorchRL's vmap)."""
        return self._fused_plan is not None

    @property
    def _vmap_qnetworkN0(self) -> Callable[[TensorDictBase, TensorDictBase], TensorDictBase]:
        if self._fused_plan is not None:
            return self._fused_critics
        return self.__dict__["_vmap_qnetworkN0_fallback"]

    @_vmap_qnetworkN0.setter
    def _vmap_qnetworkN0(self, value: Callable) -> None:
        self.__dict__["_vmap_qnetworkN0_fallback"] = value

    def _fused_critics(self, tensordict: TensorDictBase, params: TensorDictBase) -> TensorDictBase:
        """All stacked critics on ``tensordict``: ``[num_qvalue_nets, *batch, 1]`` values."""
        in_keys, out_key, layers = self._fused_plan
        x = torch.cat([tensordict.get(key) for key in in_keys], -1)
        batch_shape = x.shape[:-1]
        x = x.reshape(-1, x.shape[-1])  # addmm/baddbmm take one batch dim
        hidden = None
        for layer in layers:
            if not isinstance(layer, tuple):
                hidden = layer(hidden)
                continue
            weight, bias = params.get((*layer, "weight")), params.get((*layer, "bias"))
            if hidden is None:  # shared input: all critics' first layers in one matmul
                n, out_f, in_f = weight.shape
                hidden = torch.addmm(
                    bias.reshape(n * out_f), x, weight.reshape(n * out_f, in_f).t()
                )
                hidden = hidden.view(x.shape[0], n, out_f).transpose(0, 1)
            else:
                hidden = torch.baddbmm(bias.unsqueeze(-2), hidden, weight.transpose(-1, -2))
        # float32 Q values (and so TD targets) under bf16 autocast, as the critic MLP's own hook
        hidden = hidden.float().reshape(hidden.shape[0], *batch_shape, hidden.shape[-1])
        return TensorDict({out_key: hidden}, batch_size=hidden.shape[:-1])


class SACUpdater(GuardedUpdater):
    """SAC update step (twin Q, automatic entropy tuning, soft targets) on top of ``SACLoss``.

    Soft Actor-Critic as in Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and
    Applications" (arXiv:1812.05905): SAC v2 (no state-value net), two critics, a learned entropy
    coefficient. :attr:`loss_module` is a :class:`FusedCriticSACLoss` (``SACLoss`` with the
    critics run as one fused MLP pass; ``num_qvalue_nets=2``, ``delay_qvalue=True``, TD(0) with
    ``gamma``): it defines the losses, the parameters and the target parameters. Bootstrapping
    stops on ``("next", "terminated")`` only, so truncated transitions still bootstrap.
    :meth:`update` performs one gradient step on actor, critics and ``log_alpha`` from the summed
    losses, then a Polyak update ``target <- target + tau * (online - target)`` of the critic
    targets. The non-finite guard, the Polyak step, compilation and the state dict are those of
    :class:`~torchrl_cvae.trainers.guarded_update.GuardedUpdater`.

    What makes it fast on CPU (measured in ``benchmarks/sac_update_throughput.py``):

    * the critics are evaluated by a fused stacked-MLP pass (one ``addmm`` for both first layers,
      ``baddbmm`` after) instead of ``torch.vmap`` over ``to_module``;
    * one fused Adam over three parameter groups (one kernel per group, one ``step``);
    * the target update is a single ``torch._foreach_lerp_`` over the critic/target tensors
      (a :class:`~torchrl.objectives.SoftUpdate` is still attached, so the loss does not warn);
    * grads are set to ``None`` rather than zeroed; the batch is narrowed to the loss' in-keys once;
    * optionally (``compile=True``), the loss and its backward are compiled by inductor.

    Args:
        actor: a probabilistic actor writing ``action`` (see
            :func:`~torchrl_cvae.modules.sac_networks.make_sac_actor`).
        qvalue: one critic writing ``state_action_value`` (see
            :func:`~torchrl_cvae.modules.sac_networks.make_sac_qvalue`); ``SACLoss`` makes two
            independently initialised copies of its parameters.

    Keyword Args:
        action_spec: the action spec (sets the ``"auto"`` target entropy ``-action_dim``).
        gamma: discount. Default: ``0.99``.
        tau: Polyak coefficient of the target update. Default: ``0.005``.
        actor_lr, critic_lr, alpha_lr: Adam learning rates. Default: ``3e-4`` each.
        alpha_init: initial entropy coefficient. Default: ``1.0``.
        target_entropy: ``"auto"`` (``-action_dim``) or a number (per-task target). Default: ``"auto"``.
        loss_function: critic regression loss, ``"l2"``, ``"l1"`` or ``"smooth_l1"``. Default: ``"l2"``.
        compile: ``False``, ``True`` (inductor, with
            :class:`~torchrl_cvae.trainers.compile_options.SaveActivationsPartitioner`) or a dict
            of :func:`torch.compile` kwargs; see
            :class:`~torchrl_cvae.trainers.guarded_update.GuardedUpdater`. Default: ``False``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> from torchrl_cvae.modules.sac_networks import make_sac_actor, make_sac_qvalue
        >>> spec = Bounded(-1.0, 1.0, shape=(2,))
        >>> updater = SACUpdater(make_sac_actor(4, spec, num_cells=(16,)),
        ...                      make_sac_qvalue(4, 2, num_cells=(16,)), action_spec=spec)
        >>> flags = torch.zeros(8, 1, dtype=torch.bool)
        >>> batch = TensorDict(observation=torch.randn(8, 4), action=torch.rand(8, 2),
        ...     next=TensorDict(observation=torch.randn(8, 4), reward=torch.randn(8, 1),
        ...                     done=flags, terminated=flags, batch_size=[8]), batch_size=[8])
        >>> metrics = updater.update(batch)
        >>> sorted(metrics.keys())
        ['alpha', 'entropy', 'loss_actor', 'loss_alpha', 'loss_qvalue', 'skipped']
        >>> int(metrics["skipped"]), updater.skipped_updates
        (0, 0)
    """

    algorithm = "SAC"
    loss_keys = ("loss_actor", "loss_qvalue", "loss_alpha")
    metric_keys = ("loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy")

    def __init__(
        self,
        actor: TensorDictModule,
        qvalue: TensorDictModule,
        *,
        action_spec: TensorSpec,
        gamma: float = 0.99,
        tau: float = 0.005,
        actor_lr: float = 3e-4,
        critic_lr: float = 3e-4,
        alpha_lr: float = 3e-4,
        alpha_init: float = 1.0,
        target_entropy: float | Literal["auto"] = "auto",
        loss_function: Literal["l2", "l1", "smooth_l1"] = "l2",
        compile: bool | dict[str, Any] = False,
    ) -> None:
        check_tau(tau)
        if loss_function not in ("l2", "l1", "smooth_l1"):
            raise ValueError(
                f"loss_function must be 'l2', 'l1' or 'smooth_l1', got {loss_function!r}."
            )
        loss = FusedCriticSACLoss(
            actor,
            qvalue,
            num_qvalue_nets=2,
            loss_function=loss_function,
            alpha_init=alpha_init,
            action_spec=action_spec,
            target_entropy=target_entropy,
            delay_qvalue=True,
        )
        loss.make_value_estimator(ValueEstimators.TD0, gamma=gamma)
        # Registers the updater on the loss (no "No target network updater" warning); the
        # arithmetic of its step is GuardedUpdater's one foreach call on the same tensors.
        self.target_updater = SoftUpdate(loss, tau=tau)
        _ = loss.target_entropy  # materialise the lazy buffer: stable state_dict keys
        optimizer = torch.optim.Adam(
            [
                {"params": list(loss.actor_network_params.values(True, True)), "lr": actor_lr},
                {"params": list(loss.qvalue_network_params.values(True, True)), "lr": critic_lr},
                {"params": [loss.log_alpha], "lr": alpha_lr},
            ],
            fused=True,
        )
        online = dict(loss.qvalue_network_params.items(True, True))
        target = dict(loss.target_qvalue_network_params.items(True, True))
        super().__init__(
            loss,
            optimizer,
            online=list(online.values()),
            target=[target[key] for key in online],
            tau=tau,
            compile=compile,
        )

    def update(self, batch: TensorDictBase) -> TensorDictBase:
        """One gradient step on actor, critics and alpha, then the soft target update.

        Args:
            batch: transitions with ``observation``, ``action``, ``("next", "observation")``,
                ``("next", "reward")``, ``("next", "done")`` and ``("next", "terminated")``.
                Like ``SACLoss``, the per-sample TD error is written to ``batch["td_error"]``.

        Returns:
            A TensorDict of detached scalars: ``loss_actor``, ``loss_qvalue``, ``loss_alpha``,
            ``alpha``, ``entropy`` and ``skipped`` (1 when the step was skipped as non-finite).
        """
        return super().update(batch)
