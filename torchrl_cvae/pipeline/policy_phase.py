"""The policy phase of seeds stacked in one process: one update step of every lane at once.

:func:`stacked_updater` takes the lanes' updaters and returns what updates them all in one call,
``update(batches, active) -> list[metrics]``: a batched updater where one is registered for the
updaters' type (:data:`BATCHED_UPDATERS`, e.g. SAC's ``StackedSACUpdater``, one batched step over
the seeds' stacked parameters), otherwise :class:`SequentialUpdater`, which calls each lane's
``updater.update`` in turn, inside that lane's context (its random stream), so that each seed
updates exactly as in a run of its own.
"""

from __future__ import annotations

import contextlib
import inspect
from collections.abc import Callable, Sequence
from typing import Any

from tensordict import TensorDictBase

from torchrl_cvae.trainers.protocols import PolicyUpdater, Stateful

__all__ = ["BATCHED_UPDATERS", "SequentialUpdater", "lane_updater_state", "stacked_updater"]

#: A lane's context: its random stream (and log file) around a block of its work.
LaneContext = Callable[[], contextlib.AbstractContextManager[None]]


def _batched_updaters() -> dict[type, Callable[..., object]]:
    # The batched updaters that exist in this checkout, by the updater type they stack; each is
    # built as cls(updaters, contexts=contexts) (a seed's noise drawn in its lane's context).
    batched: dict[type, Callable[..., object]] = {}
    try:
        from torchrl_cvae.trainers.stacked_sac_updater import StackedSACUpdater
    except ImportError:
        return batched
    from torchrl_cvae.trainers import SACUpdater

    batched[SACUpdater] = StackedSACUpdater
    return batched


#: Updater type -> the class that updates several of them in one batched step.
BATCHED_UPDATERS = _batched_updaters()


class SequentialUpdater:
    """The lanes' updaters one after another, each in its lane's context: per seed, the same
    numbers as a run of its own.

    Examples:
        >>> import contextlib
        >>> class Counting:
        ...     def __init__(self): self.calls = 0
        ...     def update(self, batch): self.calls += 1; return {"skipped": 0, "batch": batch}
        >>> a, b = Counting(), Counting()
        >>> stacked = SequentialUpdater([a, b], [contextlib.nullcontext] * 2)
        >>> [out and out["batch"] for out in stacked.update(["x", "y"], [True, False])]
        ['x', None]
        >>> a.calls, b.calls
        (1, 0)
    """

    def __init__(self, updaters: Sequence[PolicyUpdater], contexts: Sequence[LaneContext]) -> None:
        self.updaters, self.contexts = list(updaters), list(contexts)

    def update(
        self, batches: Sequence[TensorDictBase | None], active: Sequence[bool]
    ) -> list[TensorDictBase | None]:
        """One update of each active lane on its batch; ``None`` for an inactive lane (and for
        one whose update failed inside its context)."""
        out: list[TensorDictBase | None] = [None] * len(self.updaters)
        for i, (updater, context) in enumerate(zip(self.updaters, self.contexts)):
            if active[i]:
                with context():
                    out[i] = updater.update(batches[i])
        return out


def stacked_updater(
    updaters: Sequence[PolicyUpdater],
    contexts: Sequence[LaneContext],
    *,
    batched: bool = True,
    compile: bool = False,
):
    """What updates the lanes' ``updaters`` together: a registered batched updater when there
    are several of one type that has one (and ``batched``; config ``stack_updates``), else a
    :class:`SequentialUpdater` running each in its lane's ``contexts``. ``compile`` goes to a
    batched updater that takes it (the config's ``compile``, as for each updater). A batched updater agrees
    with the sequential one to float rounding (its kernels sum in another order), so only the
    sequential one gives each seed its single run's CSV bit for bit."""
    kinds = {type(u) for u in updaters}
    if batched and len(updaters) > 1 and len(kinds) == 1 and kinds <= set(BATCHED_UPDATERS):
        build = BATCHED_UPDATERS[kinds.pop()]
        options = dict(contexts=list(contexts))
        if "compile" in inspect.signature(build).parameters:  # compiled as the updaters are
            options["compile"] = compile
        return build(list(updaters), **options)
    return SequentialUpdater(updaters, contexts)


def lane_updater_state(stacked, i: int, updater: PolicyUpdater) -> Stateful:
    """What lane ``i``'s checkpoint saves as its updater: the lane's ``updater`` itself, or for
    a batched updater seed ``i``'s state in the single run's format (the optimiser state lives
    in the batched updater; its ``state_dict`` gives each seed's, as tensors of their own)."""
    if isinstance(stacked, SequentialUpdater):
        return updater
    return _SeedOfBatched(stacked, i)


class _SeedOfBatched:
    # Seed i of a batched updater, as a Stateful part of that seed's checkpoint.
    def __init__(self, stacked, i: int) -> None:
        self.stacked, self.i = stacked, i

    def state_dict(self) -> dict[str, Any]:
        return self.stacked.state_dict()[self.i]

    def load_state_dict(self, state: dict[str, Any]) -> None:
        states = self.stacked.state_dict()
        states[self.i] = state
        self.stacked.load_state_dict(states)
