"""One DDPG gradient step built on TorchRL's :class:`~torchrl.objectives.DDPGLoss`."""

from __future__ import annotations

from typing import Any, Literal

import torch
from tensordict import TensorDictBase, unravel_key
from tensordict.nn import TensorDictModule
from torchrl.data import TensorSpec
from torchrl.objectives import DDPGLoss, SoftUpdate, ValueEstimators

from torchrl_cvae.trainers.guarded_update import GuardedUpdater, check_tau

__all__ = ["DDPGUpdater"]


class DDPGUpdater(GuardedUpdater):
    """DDPG update step (deterministic actor, one critic, target networks for both).

    Deep Deterministic Policy Gradient, Lillicrap et al. 2016, "Continuous control with deep
    reinforcement learning" (arXiv:1509.02971). :attr:`loss_module` is a stock
    :class:`~torchrl.objectives.DDPGLoss` with ``delay_actor=True, delay_value=True`` (target
    actor and target critic) and a TD(0) estimator with ``gamma``: the critic regresses on
    ``r + gamma * (1 - terminated) * Q'(s', mu'(s'))``, so bootstrapping stops on
    ``("next", "terminated")`` only and truncated transitions still bootstrap. The actor
    maximises ``Q(s, mu(s))`` through detached critic weights. Both losses come from the
    pre-update parameters; :meth:`update` sums them, takes one backward and one fused Adam step
    (two parameter groups), then a Polyak update ``target <- target + tau * (online - target)`` of
    the actor *and* critic targets (one ``torch._foreach_lerp_``). The non-finite guard,
    compilation and the state dict are those of
    :class:`~torchrl_cvae.trainers.guarded_update.GuardedUpdater`.

    Defaults are those of the re-tuned DDPG of Fujimoto et al. 2018 ("Addressing Function
    Approximation Error in Actor-Critic Methods", arXiv:1802.09477, ``OurDDPG`` in its code) and
    of CleanRL's ``ddpg_continuous_action.py``: Adam ``3e-4`` for actor and critic, ``tau=0.005``,
    ``gamma=0.99``, batch 256 (the caller's choice), exploration noise 0.1 of the action scale
    (:func:`~torchrl_cvae.modules.make_ddpg_exploration_policy`). Unlike CleanRL, the actor is
    updated on every step (CleanRL delays it to every second step).

    Args:
        actor: a deterministic actor writing ``action`` (see
            :func:`~torchrl_cvae.modules.make_ddpg_actor`); its parameters are trained in place.
        qvalue: a critic writing ``state_action_value`` (see
            :func:`~torchrl_cvae.modules.make_sac_qvalue`).

    Keyword Args:
        action_spec: the action spec, shape ``[action_dim]``; checked and kept as
            :attr:`action_spec` (for :func:`~torchrl_cvae.modules.make_ddpg_exploration_policy`).
            The bounds themselves are the actor's (``tanh`` onto ``[low, high]``).
        gamma: discount. Default: ``0.99``.
        tau: Polyak coefficient of both target updates. Default: ``0.005``.
        actor_lr, critic_lr: Adam learning rates. Default: ``3e-4`` each.
        loss_function: critic regression loss, ``"l2"``, ``"l1"`` or ``"smooth_l1"``.
            Default: ``"l2"``.
        compile: ``False``, ``True`` (inductor) or a dict of :func:`torch.compile` kwargs; see
            :class:`~torchrl_cvae.trainers.guarded_update.GuardedUpdater`. Default: ``False``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> from torchrl_cvae.modules import make_ddpg_actor, make_sac_qvalue
        >>> spec = Bounded(-1.0, 1.0, shape=(2,))
        >>> updater = DDPGUpdater(make_ddpg_actor(4, spec, num_cells=(16,)),
        ...                       make_sac_qvalue(4, 2, num_cells=(16,)), action_spec=spec)
        >>> flags = torch.zeros(8, 1, dtype=torch.bool)
        >>> batch = TensorDict(observation=torch.randn(8, 4), action=torch.rand(8, 2),
        ...     next=TensorDict(observation=torch.randn(8, 4), reward=torch.randn(8, 1),
        ...                     done=flags, terminated=flags, batch_size=[8]), batch_size=[8])
        >>> metrics = updater.update(batch)
        >>> sorted(metrics.keys())  # doctest: +NORMALIZE_WHITESPACE
        ['loss_actor', 'loss_value', 'pred_value_max', 'pred_value_mean', 'skipped',
         'target_value_max', 'target_value_mean']
        >>> int(metrics["skipped"]), batch["td_error"].shape
        (0, torch.Size([8]))
    """

    algorithm = "DDPG"
    loss_keys = ("loss_actor", "loss_value")
    metric_keys = (
        "loss_actor",
        "loss_value",
        "pred_value_max",
        "pred_value_mean",
        "target_value_max",
        "target_value_mean",
    )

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
        loss_function: Literal["l2", "l1", "smooth_l1"] = "l2",
        compile: bool | dict[str, Any] = False,
    ) -> None:
        check_tau(tau)
        if loss_function not in ("l2", "l1", "smooth_l1"):
            raise ValueError(
                f"loss_function must be 'l2', 'l1' or 'smooth_l1', got {loss_function!r}."
            )
        if len(action_spec.shape) != 1:
            raise ValueError(
                f"action_spec must have shape [action_dim], got {tuple(action_spec.shape)}."
            )
        self.action_spec = action_spec
        loss = DDPGLoss(
            actor, qvalue, loss_function=loss_function, delay_actor=True, delay_value=True
        )
        loss.make_value_estimator(ValueEstimators.TD0, gamma=gamma)
        # Registers the updater on the loss (no "No target network updater" warning); the
        # arithmetic of its step is GuardedUpdater's one foreach call on the same tensors.
        self.target_updater = SoftUpdate(loss, tau=tau)
        online, target = [], []
        groups = []
        for name, lr in (("actor_network", actor_lr), ("value_network", critic_lr)):
            params = dict(getattr(loss, f"{name}_params").items(True, True))
            targets = dict(getattr(loss, f"target_{name}_params").items(True, True))
            # only trained tensors: the actor's TanhModule bounds are buffers, equal in both
            keys = [key for key, p in params.items() if p.requires_grad]
            groups.append({"params": [params[key] for key in keys], "lr": lr})
            online += [params[key] for key in keys]
            target += [targets[key] for key in keys]
        optimizer = torch.optim.Adam(groups, fused=True)
        # DDPGLoss lists ("next", "action") among its in-keys, but the target actor computes it;
        # prioritised-replay weights are not read (as in SACUpdater: uniform replay)
        produced = {unravel_key(("next", key)) for key in loss.actor_network.out_keys}
        in_keys = [
            key
            for key in loss.in_keys
            if key not in produced and key != unravel_key(loss.tensor_keys.priority_weight)
        ]
        super().__init__(
            loss,
            optimizer,
            online=online,
            target=target,
            tau=tau,
            compile=compile,
            in_keys=in_keys,
        )

    def _metrics(self, out: TensorDictBase) -> TensorDictBase:
        # DDPGLoss returns per-sample Q predictions and targets; their means are what one logs
        metrics = out.select("loss_actor", "loss_value", "pred_value_max", "target_value_max")
        metrics.set("pred_value_mean", out["pred_value"].mean())
        metrics.set("target_value_mean", out["target_value"].mean())
        return metrics

    def update(self, batch: TensorDictBase) -> TensorDictBase:
        """One gradient step on actor and critic, then the soft update of both targets.

        Args:
            batch: transitions with ``observation``, ``action``, ``("next", "observation")``,
                ``("next", "reward")``, ``("next", "done")`` and ``("next", "terminated")``.
                Like ``DDPGLoss``, the per-sample squared TD error is written to
                ``batch["td_error"]``.

        Returns:
            A TensorDict of detached scalars: ``loss_actor``, ``loss_value``, ``pred_value_max``,
            ``pred_value_mean``, ``target_value_max``, ``target_value_mean`` (the critic's
            predictions and TD targets on the batch) and ``skipped`` (1 when the step was
            skipped as non-finite).
        """
        return super().update(batch)
