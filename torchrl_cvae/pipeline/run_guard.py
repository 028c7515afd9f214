"""Run safety behind one object, so that the training loop reads as the algorithm.

:class:`RunGuard` owns what keeps a long run safe to stop and to resume: ``status.json``
(running, finished, failed), the SIGTERM handler (a stop waits for a checkpoint or a CSV row to be
whole), the limits on non-finite env steps and policy updates, whole checkpoints and CSV rows
(a full disk stops the run with one line that says what to free), and the run's
log file, which takes TorchRL's log lines so that the console shows only the progress bar, where
the results go, and errors.
"""

from __future__ import annotations

import logging
import contextlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from omegaconf import DictConfig

from torchrl_cvae.pipeline.run_dir import RunError, RunFiles, RunStatus, recorded
from torchrl_cvae.record import MetricsCSV
from torchrl_cvae.trainers.protocols import PolicyUpdater
from torchrl_cvae.utils import CheckpointWriteError, save_checkpoint

#: The loggers whose records go to the run's ``run.log`` instead of the console.
LIBRARY_LOGGERS = ("torchrl",)


class RunGuard:
    """Status, signals, limits, checkpoints and the log file of one run.

    Example:
        >>> import tempfile
        >>> from omegaconf import OmegaConf
        >>> cfg = OmegaConf.create(dict(algorithm=dict(name="sac"), task=dict(name="hopper"),
        ...     seed=0, total_frames=10, max_nonfinite_env_steps=2, max_consecutive_nonfinite=3))
        >>> guard = RunGuard(RunFiles(tempfile.mkdtemp()), cfg)
        >>> with guard.running():
        ...     guard.check_env_steps(nonfinite=2)  # at the limit, not beyond it
        >>> guard.status.env_steps
        0
    """

    def __init__(self, files: RunFiles, cfg: DictConfig) -> None:
        self.files = files
        self.status = RunStatus(files, cfg)
        self.max_nonfinite_env_steps = cfg.max_nonfinite_env_steps
        self.max_consecutive_nonfinite = cfg.max_consecutive_nonfinite

    @contextmanager
    def running(self, *, signals: bool = True) -> Iterator[RunGuard]:
        """``running`` on entry, ``finished`` or ``failed`` on exit (:func:`~.run_dir.recorded`;
        ``signals=False`` for runs that share a process and one SIGTERM handler), with the
        library loggers writing to ``run.log``."""
        with _library_logs_to(self.files.log) as self._log_handler:
            with recorded(self.status, signals=signals):
                yield self

    def logs_here(self) -> contextlib.AbstractContextManager[None]:
        """The library loggers writing to this run's ``run.log`` during the block (inside
        :meth:`running`): for runs that share a process, each around its own work."""
        return _routed_to(self._log_handler)

    def log_failure(self, err: BaseException) -> None:
        """``err`` with its traceback in ``run.log`` (inside :meth:`running`): a run that shares
        its process with other seeds has no traceback of its own on the console."""
        record = logging.LogRecord(
            "torchrl_cvae",
            logging.ERROR,
            __file__,
            0,
            "the run failed:",
            None,
            (type(err), err, err.__traceback__),
        )
        self._log_handler.handle(record)

    def check_stop(self) -> None:
        """Stop here if a SIGTERM arrived that library code swallowed."""
        self.status.raise_if_terminated()

    def check_env_steps(self, nonfinite: int) -> None:
        """Stop once the real env returned more than ``max_nonfinite_env_steps`` bad steps."""
        if nonfinite > self.max_nonfinite_env_steps:
            raise FloatingPointError(
                f"the real env returned {nonfinite} non-finite transitions (max_nonfinite_env_steps"
                f"={self.max_nonfinite_env_steps}); check the simulator and its wrappers. The last "
                f"checkpoint ({self.files.checkpoint}) holds the state before."
            )

    def check_updates(self, updater: PolicyUpdater) -> None:
        """Stop after ``max_consecutive_nonfinite`` skipped policy updates in a row."""
        if updater.consecutive_skips >= self.max_consecutive_nonfinite:
            raise FloatingPointError(
                f"{updater.consecutive_skips} policy updates in a row had non-finite losses or "
                f"gradients (max_consecutive_nonfinite={self.max_consecutive_nonfinite}); the last "
                f"checkpoint ({self.files.checkpoint}) holds the last finite state."
            )

    def whole(self) -> contextlib.AbstractContextManager[None]:
        """A block that a SIGTERM does not cut in half (a CSV row and its count)."""
        return self.status.deferred_stop()

    def save(self, state: Callable[[], dict[str, Any]], paths: list[str], env_steps: int) -> None:
        """The run's state, gathered once, written whole to each of ``paths``; a write of the
        resume checkpoint moves ``status.json`` to ``env_steps``."""
        if not paths:
            return
        with self.whole():
            gathered = state()
            try:
                for path in paths:
                    save_checkpoint(path, gathered)
            except CheckpointWriteError as err:  # one line that says what to free
                raise RunError(err.strerror) from err
            if self.files.checkpoint in paths:
                self.status.write("running", env_steps=env_steps)

    def write_row(self, metrics_csv: MetricsCSV, row: dict[str, float]) -> None:
        """Append an evaluation row whole (a SIGTERM waits for it; a full disk leaves the file
        as it was and stops the run with what to free)."""
        with self.whole():
            try:
                metrics_csv.write(row)
            except OSError as err:
                raise RunError(
                    f"cannot write {metrics_csv.path} ({err.strerror or err}): free space on its "
                    "disk and resume with resume=auto."
                ) from err


@contextmanager
def _library_logs_to(path: str) -> Iterator[logging.Handler]:
    # TorchRL logs INFO lines ("Initialized LazyTensorStorage ...") to the console through its own
    # handler; they would break into the progress bar. For the run, they go to run.log instead.
    handler = logging.FileHandler(path)
    handler.setFormatter(logging.Formatter("%(asctime)s [%(name)s][%(levelname)s] %(message)s"))
    try:
        with _routed_to(handler):
            yield handler
    finally:
        handler.close()


@contextmanager
def _routed_to(handler: logging.Handler) -> Iterator[None]:
    saved = []
    for name in LIBRARY_LOGGERS:
        logger = logging.getLogger(name)
        saved.append((logger, logger.handlers[:], logger.propagate))
        logger.handlers, logger.propagate = [handler], False
    try:
        yield
    finally:
        for logger, handlers, propagate in saved:
            logger.handlers, logger.propagate = handlers, propagate
