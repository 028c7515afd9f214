"""What :class:`~torchrl_cvae.trainers.StackedSACUpdater` checks of the updaters it stacks, and
the one private torchrl call it makes."""

from __future__ import annotations

from collections.abc import Sequence

from torch import nn

from torchrl_cvae.trainers.sac_updater import SACUpdater, _stacked_mlp_plan

__all__ = ["ADAM_KEYS", "check_stackable", "drop_loss_cache"]

ADAM_KEYS = ("lr", "betas", "eps", "weight_decay", "amsgrad", "maximize", "foreach", "fused",
             "capturable", "differentiable", "decoupled_weight_decay")
"""The Adam settings that must agree across the stacked seeds."""


def check_stackable(updaters: Sequence[SACUpdater]) -> None:
    """A ``ValueError`` unless ``updaters`` are distinct ``SACUpdater`` s of one architecture
    (plain MLPs of ``make_sac_actor``/``make_sac_qvalue``), one set of hyper-parameters and
    SACUpdater's optimiser groups (actor, critics, ``log_alpha``). Nothing is modified."""
    if not updaters:
        raise ValueError("StackedSACUpdater needs at least one SACUpdater.")
    if any(not isinstance(u, SACUpdater) for u in updaters):
        raise ValueError("StackedSACUpdater stacks SACUpdaters only, got "
                         f"{sorted({type(u).__name__ for u in updaters})}.")
    if len({id(u) for u in updaters}) != len(updaters):
        raise ValueError("the same SACUpdater appears twice: each seed needs its own.")
    ref = updaters[0].loss_module
    if _stacked_mlp_plan(ref.qvalue_network) is None:
        raise ValueError("StackedSACUpdater needs plain MLP critics (make_sac_qvalue).")
    if ref.skip_done_states or ref.min_log_alpha is not None or ref.max_log_alpha is not None:
        raise ValueError("StackedSACUpdater supports SACLoss without skip_done_states and "
                         "without alpha bounds, as SACUpdater builds it.")
    for u in updaters:  # checked before anything is stacked: no half-done state
        loss = u.loss_module
        expected = [list(loss.actor_network_params.values(True, True)),
                    list(loss.qvalue_network_params.values(True, True)), [loss.log_alpha]]
        got = [g["params"] for g in u.optimizer.param_groups]
        if [[id(p) for p in g] for g in got] != [[id(p) for p in g] for g in expected]:
            raise ValueError("a SACUpdater's optimiser groups are not (actor, critics, "
                             "log_alpha) as SACUpdater builds them.")

    def signature(u: SACUpdater) -> tuple:
        loss = u.loss_module
        shapes = [(tuple(k), tuple(v.shape)) for k, v in loss.state_dict().items()]
        dist = loss.actor_network.module[-1].distribution_kwargs
        return (repr(loss.actor_network), repr(loss.qvalue_network), shapes, u.tau,
                float(loss.value_estimator.gamma), loss.loss_function,
                float(loss.target_entropy), dist["low"].tolist(), dist["high"].tolist(),
                [{k: g.get(k) for k in ADAM_KEYS} for g in u.optimizer.param_groups],
                [len(g["params"]) for g in u.optimizer.param_groups])

    first = signature(updaters[0])
    for i, u in enumerate(updaters[1:], 1):
        if signature(u) != first:
            raise ValueError(f"SACUpdater {i} differs from SACUpdater 0 in architecture or "
                             "hyper-parameters: StackedSACUpdater needs them all the same.")


def drop_loss_cache(loss: nn.Module) -> None:
    """Drop what torchrl's loss cached from its parameters (its detached critic weights): once a
    parameter's ``.data`` points into the stacked storage, a cached detached alias would read the
    old storage. torchrl's private ``LossModule._erase_cache``; fails loudly if it goes."""
    erase = getattr(loss, "_erase_cache", None)
    if erase is None:
        raise RuntimeError("torchrl's LossModule._erase_cache is gone: StackedSACUpdater cannot "
                           "drop the loss' cached parameter aliases; update drop_loss_cache.")
    erase()
