"""One SAC gradient step built on TorchRL's :class:`~torchrl.objectives.SACLoss`, made fast on CPU."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any, Literal

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import TensorSpec
from torchrl.objectives import SACLoss, SoftUpdate, ValueEstimators

from torchrl_cvae.trainers.compile_options import inductor_compile_kwargs

__all__ = ["SACUpdater"]

_METRIC_KEYS = ("loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy")


def _stacked_mlp_evaluator(qvalue_network: TensorDictModule) -> Callable | None:
    """Evaluate all stacked critics of an MLP ``qvalue_network`` in one pass (fused twin Q).

    ``SACLoss`` calls ``_vmap_qnetworkN0(td, params)`` with ``params`` stacked along a leading
    ``[num_qvalue_nets]`` dim. Its default (``torch.vmap`` over ``to_module``) costs Python time and
    does not compile cleanly (it mutates a pytree registry on every call). For a plain
    ``Linear``/parameter-free-activation MLP the same result is: one ``addmm`` for the first layer
    of all critics at once (the input is shared), then ``baddbmm`` per layer. Returns ``None``
    (keep TorchRL's vmap) for any other architecture.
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
    in_keys = list(qvalue_network.in_keys)
    out_key = qvalue_network.out_keys[0]

    def evaluate(tensordict: TensorDictBase, params: TensorDictBase) -> TensorDictBase:
        x = torch.cat([tensordict.get(key) for key in in_keys], -1)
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
        return TensorDict({out_key: hidden}, batch_size=hidden.shape[:-1])

    return evaluate


class SACUpdater:
    """SAC update step (twin Q, automatic entropy tuning, soft targets) on top of ``SACLoss``.

    :attr:`loss_module` is a stock :class:`~torchrl.objectives.SACLoss` (SAC v2: no state-value
    net, ``num_qvalue_nets=2``, ``delay_qvalue=True``, TD(0) with ``gamma``): it defines the
    losses, the parameters and the target parameters. Bootstrapping stops on
    ``("next", "terminated")`` only, so truncated transitions still bootstrap. :meth:`update`
    performs one gradient step on actor, critics and ``log_alpha`` from the summed losses, then a
    Polyak update ``target <- target + tau * (online - target)`` of the critic targets.

    What makes it fast on CPU (measured in ``benchmarks/sac_update_throughput.py``):

    * the critics are evaluated by a fused stacked-MLP pass (one ``addmm`` for both first layers,
      ``baddbmm`` after) instead of ``torch.vmap`` over ``to_module``;
    * one fused Adam over three parameter groups (one kernel per group, one ``step``);
    * the target update is a single ``torch._foreach_lerp_`` over the critic/target tensors
      (a :class:`~torchrl.objectives.SoftUpdate` is still attached, so the loss does not warn);
    * grads are set to ``None`` rather than zeroed; the batch is narrowed to the loss' in-keys once;
    * optionally (``compile=True``), the loss and its backward are compiled by inductor, which is
      what makes the update faster than a hand-written eager one.

    Non-finite guard: if the total loss or any gradient is not finite, no optimiser step and no
    target update happen; :attr:`skipped_updates` and :attr:`consecutive_skips` are incremented
    and the returned ``skipped`` is 1. A finite update resets :attr:`consecutive_skips`.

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
        compile: ``False``; ``True`` to :func:`torch.compile` the loss forward (and through
            AOTAutograd its backward) with inductor; or a dict of :func:`torch.compile` kwargs,
            e.g. ``{"backend": "aot_eager"}``. With inductor, the joint graph is split by
            :class:`~torchrl_cvae.trainers.compile_options.SaveActivationsPartitioner` (saved float
            activations instead of bool ReLU masks, whose CPU kernels are slow). The finite check,
            optimiser step and target update stay eager. Compilation happens on the first
            :meth:`update`; if it fails (no C++ compiler, say), a ``RuntimeWarning`` names the
            error and the updates run eagerly (:attr:`compiled` turns ``False``). Default:
            ``False``.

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
        if not 0.0 < tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], got {tau}.")
        if loss_function not in ("l2", "l1", "smooth_l1"):
            raise ValueError(
                f"loss_function must be 'l2', 'l1' or 'smooth_l1', got {loss_function!r}."
            )
        self.tau = float(tau)
        self.loss_module = SACLoss(
            actor,
            qvalue,
            num_qvalue_nets=2,
            loss_function=loss_function,
            alpha_init=alpha_init,
            action_spec=action_spec,
            target_entropy=target_entropy,
            delay_qvalue=True,
        )
        self.loss_module.make_value_estimator(ValueEstimators.TD0, gamma=gamma)
        # Registers the updater on the loss (no "No target network updater" warning); the
        # arithmetic of its step is done below with one foreach call on the same tensors.
        self.target_updater = SoftUpdate(self.loss_module, tau=tau)
        self.loss_module.target_entropy  # materialise the lazy buffer: stable state_dict keys
        evaluator = _stacked_mlp_evaluator(self.loss_module.qvalue_network)
        if evaluator is not None:
            self.loss_module._vmap_qnetworkN0 = evaluator
        loss = self.loss_module
        self._in_keys = list(loss.in_keys)
        self.optimizer = torch.optim.Adam(
            [
                {"params": list(loss.actor_network_params.values(True, True)), "lr": actor_lr},
                {"params": list(loss.qvalue_network_params.values(True, True)), "lr": critic_lr},
                {"params": [loss.log_alpha], "lr": alpha_lr},
            ],
            fused=True,
        )
        self._params = [p for group in self.optimizer.param_groups for p in group["params"]]
        online = dict(loss.qvalue_network_params.items(True, True))
        target = dict(loss.target_qvalue_network_params.items(True, True))
        # load_state_dict copies in place, so these stay the live tensors after a restore
        self._online = [online[key].data for key in online]
        self._target = [target[key].data for key in online]
        self.skipped_updates = 0
        self.consecutive_skips = 0
        self._loss_step = self._compute_loss
        self._compile_checked = True
        if compile:
            options = inductor_compile_kwargs(compile if isinstance(compile, dict) else {})
            self._loss_step = torch.compile(self._compute_loss, **options)
            self._compile_checked = False  # compilation happens on the first call

    @property
    def compiled(self) -> bool:
        """Whether the loss runs compiled (``False`` after falling back to eager)."""
        return self._loss_step != self._compute_loss  # bound methods: compare with ==, not is

    def _run_loss(self, batch: TensorDictBase) -> tuple[torch.Tensor, TensorDictBase, torch.Tensor]:
        if self._compile_checked:
            return self._loss_step(batch)
        try:
            result = self._loss_step(batch)
        except Exception as err:  # noqa: BLE001 - a compiler failure, or a bad batch:
            result = self._compute_loss(batch)  # a bad batch raises here, with eager's error
            root: BaseException = err
            # BackendCompilerFailed keeps the compiler's own error as inner_exception
            while (inner := getattr(root, "inner_exception", None) or root.__cause__) is not None:
                root = inner
            reason = (str(root).strip().splitlines() or [""])[0]
            warnings.warn(
                f"torch.compile of the SAC loss failed ({type(root).__name__}: {reason}); "
                "the SAC updates run eagerly.",
                RuntimeWarning,
                stacklevel=3,
            )
            self._loss_step = self._compute_loss
        self._compile_checked = True
        return result

    def _compute_loss(
        self, batch: TensorDictBase
    ) -> tuple[torch.Tensor, TensorDictBase, torch.Tensor]:
        out = self.loss_module(batch)
        total = out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]
        return total, out.detach(), batch.get(self.loss_module.tensor_keys.priority)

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
        total, out, td_error = self._run_loss(batch.select(*self._in_keys))
        batch.set(self.loss_module.tensor_keys.priority, td_error.detach())
        self.optimizer.zero_grad(set_to_none=True)
        total.backward()
        grads = [p.grad for p in self._params if p.grad is not None]
        finite = torch.isfinite(total)
        if grads:
            finite = finite & torch.stack(torch._foreach_norm(grads)).isfinite().all()
        if bool(finite):
            self.optimizer.step()
            with torch.no_grad():
                torch._foreach_lerp_(self._target, self._online, self.tau)
            self.consecutive_skips = 0
            skipped = 0
        else:
            self.optimizer.zero_grad(set_to_none=True)
            self.skipped_updates += 1
            self.consecutive_skips += 1
            skipped = 1
        metrics = out.select(*_METRIC_KEYS)
        metrics.set("skipped", torch.tensor(skipped))
        return metrics

    def state_dict(self) -> dict[str, Any]:
        """Loss module (actor, critics, targets, ``log_alpha``), optimiser and counters."""
        return {
            "loss_module": self.loss_module.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "skipped_updates": self.skipped_updates,
            "consecutive_skips": self.consecutive_skips,
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned (in place: optimiser references stay valid)."""
        self.loss_module.load_state_dict(state_dict["loss_module"])
        self.optimizer.load_state_dict(state_dict["optimizer"])
        self.skipped_updates = int(state_dict["skipped_updates"])
        self.consecutive_skips = int(state_dict["consecutive_skips"])
