"""One seed's run inside a process that runs several (``seeds=[...]``): a lane.

A lane holds everything a single run has (its config, run folder and guard, its random stream,
envs, recipe, buffers, collector, CSV, loop state and phase timer) and keeps it apart from the
other lanes: :meth:`Lane.context` puts the lane's global random states and its ``run.log`` in
place around each block of its work, and an error in that block fails this lane alone, recorded
in its ``status.json`` as a single run's would be. A single run is one lane.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from typing import Any

from omegaconf import DictConfig

from torchrl_cvae.pipeline.loop_state import LoopState, PhaseTimer
from torchrl_cvae.pipeline.rng_stream import RNGStream
from torchrl_cvae.pipeline.run_dir import RunStart, stop_on_sigterm
from torchrl_cvae.pipeline.run_guard import LIBRARY_LOGGERS, RunGuard
from torchrl_cvae.utils import exit_within

__all__ = ["Lane", "running", "running_lanes"]


@dataclass(eq=False)
class Lane:
    """One seed's run among the lanes of a process. The parts are built inside the lane's
    :meth:`context` (``train.build_lane``), after the lane's status says ``running``."""

    cfg: DictConfig
    start: RunStart
    guard: RunGuard
    rng: RNGStream
    train_env: Any = None
    eval_env: Any = None
    recipe: Any = None
    real_rb: Any = None
    model_rb: Any = None
    collector: Any = None
    collected: Iterator[Any] | None = None
    metrics_csv: Any = None
    wandb: Any = None
    checkpointed: dict[str, Any] = field(default_factory=dict)
    loop: LoopState = field(default_factory=LoopState)
    timer: PhaseTimer = field(default_factory=PhaseTimer)
    start_wall: float = 0.0
    batch: Any = None  # the real steps of the current iteration
    updates_due: int = 0  # the policy updates they call for
    stage: str = "new"  # new | running | finished | failed
    error: BaseException | None = None
    _recording: ExitStack = field(default_factory=ExitStack)

    @property
    def running(self) -> bool:
        """Whether the lane still has work to do (not finished, not failed)."""
        return self.stage == "running"

    @property
    def done(self) -> bool:
        """Whether the lane reached ``total_frames``."""
        return self.loop.env_steps >= self.cfg.total_frames

    def open(self) -> None:
        """``status.json`` says ``running``; ``run.log`` takes the library's log lines."""
        self._recording.enter_context(self.guard.running(signals=False))
        self.stage = "running"

    @contextmanager
    def context(self, *, torch_only: bool = False) -> Iterator[None]:
        """The lane's random states (all of them, or with ``torch_only`` torch's alone: for the
        policy phase's inner loop, which draws from torch only) and its ``run.log`` in place
        around the block. An :class:`Exception` in the block fails this lane alone (the others
        go on); a ``BaseException`` (SIGTERM's ``Terminated``, Ctrl-C, submitit's requeue exit,
        also when library code turned it into an error: :func:`~torchrl_cvae.utils.exit_within`)
        passes and stops them all."""
        try:
            with self.rng.active(torch_only=torch_only), self.guard.logs_here():
                yield
        except Exception as err:
            ended = exit_within(err)
            if ended is not err:  # a signal handler's exit, not this lane's failure
                raise ended from err
            self.fail(err)

    def fail(self, err: Exception) -> None:
        """Record ``err`` as this lane's end, as a single run would (``failed`` and the error's
        first line in ``status.json``, the traceback in ``run.log``)."""
        self.stage, self.error = "failed", err
        self.guard.log_failure(err)
        self._recording.__exit__(type(err), err, err.__traceback__)

    def finish(self) -> None:
        """``status.json`` says ``finished``."""
        self.stage = "finished"
        self._recording.close()

    def abort(self, err: BaseException) -> None:
        """What stops every lane (a SIGTERM, a kill): recorded like a single run's stop. A
        SIGTERM's handler may turn ``err`` into ``Terminated``; that is raised on."""
        self.stage, self.error = "failed", err
        self._recording.__exit__(type(err), err, err.__traceback__)


def running(lanes: Sequence[Lane]) -> Iterator[Lane]:
    """The lanes still running, each checked when its turn comes (one may fail on the way)."""
    return (lane for lane in lanes if lane.running)


@contextmanager
def running_lanes(lanes: Sequence[Lane]) -> Iterator[Sequence[Lane]]:
    """Every lane ``running`` (``status.json``, ``run.log``) under one SIGTERM handler that stops
    them all; at the end, each lane still open is ``finished``, or ``failed`` with what stopped
    the process."""
    loggers = [logging.getLogger(name) for name in LIBRARY_LOGGERS]
    saved = [(logger, logger.handlers[:], logger.propagate) for logger in loggers]
    try:
        with stop_on_sigterm([lane.guard.status for lane in lanes]):
            try:
                for lane in lanes:
                    lane.open()
                yield lanes
            except BaseException as err:
                raised: BaseException = err
                for lane in lanes:
                    if lane.stage in ("new", "running"):
                        try:
                            lane.abort(err)
                        except BaseException as turned:  # Terminated, after a SIGTERM
                            raised = turned
                raise raised
            for lane in running(lanes):
                lane.finish()
    finally:
        # Lanes end in any order, each restoring the loggers as it found them: undo them all.
        for logger, handlers, propagate in saved:
            logger.handlers, logger.propagate = handlers, propagate
