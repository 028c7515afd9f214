"""What the off-policy updaters share: a guarded gradient step, a foreach Polyak step, compilation.

:class:`GuardedUpdater` owns the parts of an update that do not depend on the algorithm, so that
:class:`~torchrl_cvae.trainers.SACUpdater` and :class:`~torchrl_cvae.trainers.DDPGUpdater` only
build their TorchRL loss module, optimiser and (online, target) parameter lists.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import torch
from tensordict import NestedKey, TensorDictBase
from torchrl.objectives import LossModule

from torchrl_cvae.trainers.compiled_call import CompiledCall

__all__ = ["GuardedUpdater"]


def check_tau(tau: float) -> float:
    """``tau`` as a float, or a ``ValueError`` if it is not in ``(0, 1]``."""
    if not 0.0 < tau <= 1.0:
        raise ValueError(f"tau must be in (0, 1], got {tau}.")
    return float(tau)


class GuardedUpdater:
    """One guarded gradient step on a TorchRL loss module, then a Polyak update of its targets.

    Subclasses build the loss module, the optimiser and the lists of online and target tensors,
    set :attr:`algorithm`, :attr:`loss_keys` and :attr:`metric_keys`, and call this ``__init__``.
    :meth:`update` then does, for every algorithm:

    1. the loss forward (compiled or eager, see ``compile``) on the batch narrowed to the loss'
       in-keys; the total loss is the sum of the :attr:`loss_keys` entries;
    2. one backward, grads set to ``None`` rather than zeroed;
    3. the non-finite guard: if the total loss or any gradient is not finite (one
       ``torch._foreach_norm`` over all grads), no optimiser step and no target update happen,
       the grads are dropped, :attr:`skipped_updates` and :attr:`consecutive_skips` grow by one
       and the returned ``skipped`` is 1. A finite update resets :attr:`consecutive_skips`;
    4. otherwise one optimiser step and one ``torch._foreach_lerp_`` over all target tensors:
       ``target <- target + tau * (online - target)``.

    Args:
        loss_module: the TorchRL loss; its output holds the :attr:`loss_keys` and
            :attr:`metric_keys`, and it writes its priority key (``td_error``) into the batch.
        optimizer: steps every trained parameter (the gradient guard checks all of them).

    Keyword Args:
        online: the online tensors of the Polyak step (e.g. the critic parameters).
        target: their targets, in the same order.
        tau: Polyak coefficient, in ``(0, 1]``.
        compile: ``False``; ``True`` to :func:`torch.compile` the loss forward (and through
            AOTAutograd its backward) with inductor and the settings of
            :func:`~torchrl_cvae.trainers.compile_options.inductor_compile_kwargs`; or a dict of
            :func:`torch.compile` kwargs, e.g. ``{"backend": "aot_eager"}``. The guard, the
            optimiser step and the target update stay eager. Compilation happens on the first
            :meth:`update`; if it fails (no C++ compiler, say), one ``RuntimeWarning`` names the
            root cause and the updates run eagerly (:attr:`compiled` turns ``False``). A bad
            batch still raises eager's own error, without the warning.
        in_keys: the batch entries the loss reads (the batch is narrowed to them once, before
            the loss). Default: ``loss_module.in_keys``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> from torchrl_cvae.modules import make_ddpg_actor, make_sac_qvalue
        >>> from torchrl_cvae.trainers import DDPGUpdater
        >>> spec = Bounded(-1.0, 1.0, shape=(1,))
        >>> updater = DDPGUpdater(make_ddpg_actor(3, spec, num_cells=(8,)),
        ...                       make_sac_qvalue(3, 1, num_cells=(8,)), action_spec=spec)
        >>> isinstance(updater, GuardedUpdater)
        True
        >>> flags, nan = torch.zeros(4, 1, dtype=torch.bool), torch.full((4, 1), float("nan"))
        >>> batch = TensorDict(observation=torch.randn(4, 3), action=torch.rand(4, 1),
        ...     next=TensorDict(observation=torch.randn(4, 3), reward=nan,
        ...                     done=flags, terminated=flags, batch_size=[4]), batch_size=[4])
        >>> metrics = updater.update(batch)  # a NaN reward: no step, counted
        >>> int(metrics["skipped"]), updater.skipped_updates, updater.consecutive_skips
        (1, 1, 1)
    """

    #: Named in the compile-fallback warning.
    algorithm: ClassVar[str] = "RL"
    #: Loss-module outputs summed into the total loss.
    loss_keys: ClassVar[tuple[str, ...]] = ()
    #: The metrics :meth:`update` returns (besides ``skipped``); by default loss-module outputs.
    metric_keys: ClassVar[tuple[str, ...]] = ()

    def __init__(
        self,
        loss_module: LossModule,
        optimizer: torch.optim.Optimizer,
        *,
        online: Sequence[torch.Tensor],
        target: Sequence[torch.Tensor],
        tau: float,
        compile: bool | dict[str, Any] = False,
        in_keys: Sequence[NestedKey] | None = None,
    ) -> None:
        if not self.loss_keys:
            raise TypeError(f"{type(self).__name__} must set loss_keys.")
        if len(online) != len(target) or any(o.shape != t.shape for o, t in zip(online, target)):
            raise ValueError("online and target must be tensors of matching shapes, in order.")
        self.loss_module = loss_module
        self.optimizer = optimizer
        self.tau = check_tau(tau)
        self._in_keys = list(loss_module.in_keys if in_keys is None else in_keys)
        self._params = [p for group in optimizer.param_groups for p in group["params"]]
        # .data: the lerp must not be recorded by autograd; load_state_dict copies in place, so
        # these stay the live tensors after a restore
        self._online = [t.data for t in online]
        self._target = [t.data for t in target]
        self.skipped_updates = 0
        self.consecutive_skips = 0
        self._loss_step = CompiledCall(
            self._compute_loss,
            compile=compile,
            what=f"the {self.algorithm} loss",
            fallback=f"the {self.algorithm} updates run eagerly",
        )

    @property
    def compiled(self) -> bool:
        """Whether the loss runs compiled (``False`` after falling back to eager)."""
        return self._loss_step.compiled

    def _compute_loss(
        self, batch: TensorDictBase
    ) -> tuple[torch.Tensor, TensorDictBase, torch.Tensor | None]:
        out = self.loss_module(batch)
        total = out[self.loss_keys[0]]
        for key in self.loss_keys[1:]:
            total = total + out[key]
        # the loss wrote the per-sample priority into `batch`; returned so that a compiled call
        # hands it back too (update() copies it to the caller's batch)
        return total, out.detach(), batch.get(self.loss_module.tensor_keys.priority, None)

    def _metrics(self, out: TensorDictBase) -> TensorDictBase:
        """The :attr:`metric_keys` (detached scalars) from the loss output; subclasses that derive
        some must list them in :attr:`metric_keys` too."""
        return out.select(*self.metric_keys)

    def update(self, batch: TensorDictBase) -> TensorDictBase:
        """One guarded gradient step, then the Polyak update of the targets.

        Args:
            batch: transitions holding the loss module's in-keys. Like the TorchRL loss, the
                per-sample TD error is written to ``batch["td_error"]`` (the priority key).

        Returns:
            A TensorDict of detached scalars: the :attr:`metric_keys` and ``skipped`` (1 when the
            step was skipped as non-finite, else 0).
        """
        total, out, td_error = self._loss_step(batch.select(*self._in_keys))
        if td_error is not None:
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
        metrics = self._metrics(out)
        metrics.set("skipped", torch.tensor(skipped))
        return metrics

    def state_dict(self) -> dict[str, Any]:
        """Loss module (online and target parameters), optimiser and skip counters."""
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
