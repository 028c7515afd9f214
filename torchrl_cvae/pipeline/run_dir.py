"""The run folder: what a fresh start and a resume may find there, and what they write.

A run folder holds ``config.yaml`` (the resolved config), ``metrics.csv`` (one row per
evaluation), ``checkpoint.pt``, ``status.json`` (running, finished or failed; read by
:mod:`~torchrl_cvae.pipeline.sweep_status`), ``provenance.jsonl`` (command, commit and versions
of each start and resume: :mod:`~torchrl_cvae.pipeline.provenance`) and ``run.log`` (the
library's log lines). Every refusal here is a :class:`RunError` whose one-line message
names the file or the key and says what to do; the script prints it without a traceback. Nothing
is written before every check has passed (a resume loads its checkpoint first), and ``config.yaml`` is replaced atomically, so a kill at
any moment leaves a folder that can be resumed (or, before the first checkpoint, started anew).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from typing import Any

import yaml
from omegaconf import DictConfig, OmegaConf

from torchrl_cvae.pipeline.run_owner import live_owner
from torchrl_cvae.utils import CorruptCheckpointError, exit_within, load_checkpoint

#: Keys a resumed run may change: where the folder is, how far to go, what it shows and keeps.
RESUMABLE_KEYS = frozenset(
    {
        "resume",
        "total_frames",
        "progress",
        "run_dir",
        "threads",
        "keep_checkpoints_at",
        "stack_updates",
    }
)
#: Keys (dotted paths) added to the config after runs were saved, with the value that means "as
#: before": a saved run without the key resumes (and loads for figures) as if it had had it.
ADDED_KEYS: dict[str, Any] = {
    "keep_checkpoints_at": [],
    "model.compile": False,
    "gate": None,
    "precision": "fp32",
    "seeds": None,
    "stack_updates": True,
}


class RunError(RuntimeError):
    """A run that cannot start or go on; the message names the file or key and what to do."""


class LanesFailed(RunError):
    """Some of the runs stacked in one process failed (each alone, the others went on); each
    failed run's ``status.json`` holds its error."""


@dataclass(frozen=True)
class RunFiles:
    """The paths of one run folder."""

    run_dir: str

    @property
    def config(self) -> str:
        return os.path.join(self.run_dir, "config.yaml")

    @property
    def checkpoint(self) -> str:
        return os.path.join(self.run_dir, "checkpoint.pt")

    @property
    def metrics(self) -> str:
        return os.path.join(self.run_dir, "metrics.csv")

    @property
    def status(self) -> str:
        return os.path.join(self.run_dir, "status.json")

    @property
    def provenance(self) -> str:
        return os.path.join(self.run_dir, "provenance.jsonl")

    @property
    def log(self) -> str:
        """``run.log``: the library's log lines (TorchRL's INFO), kept off the console."""
        return os.path.join(self.run_dir, "run.log")

    def kept_checkpoint(self, env_steps: int) -> str:
        """The copy of the checkpoint kept at ``env_steps`` (config ``keep_checkpoints_at``)."""
        return os.path.join(self.run_dir, f"checkpoint_{env_steps}.pt")


@dataclass(frozen=True)
class RunStart:
    """What :func:`prepare_run_dir` decided: start anew, resume, or (resume=auto) nothing to do."""

    files: RunFiles
    resume: bool
    finished: bool = False  # resume=auto found the run finished at total_frames already
    checkpoint: dict[str, Any] | None = None  # the state to resume from, loaded and checked


def prepare_run_dir(cfg: DictConfig) -> RunStart:
    """Check ``cfg.run_dir`` for a fresh start or a resume, then write ``config.yaml`` atomically.

    ``resume=auto`` (what a re-launched sweep needs) resumes a run that has a checkpoint, skips one
    whose ``status.json`` says it finished at ``total_frames`` or beyond, and starts anew where
    there is nothing to resume (a folder killed before its first checkpoint is started over).
    """
    return write_start(cfg, check_run_dir(cfg))


def write_start(cfg: DictConfig, start: RunStart) -> RunStart:
    """The folder of a checked ``start`` made, with ``config.yaml`` (nothing for a finished run
    that ``resume=auto`` skips)."""
    return start if start.finished else _write_start(cfg, start)


def check_run_dir(cfg: DictConfig) -> RunStart:
    """What :func:`prepare_run_dir` decides, without writing ``config.yaml``: for several runs
    in one process, all checked before any is written. (``resume=auto`` removes the files of a
    run killed before its first checkpoint here: it starts over.)"""
    files = RunFiles(cfg.run_dir)
    _check_folder_path(files.run_dir)
    if (owner := live_owner(read_status(files.status))) is not None:
        raise RunError(
            f"{files.run_dir} is being run by process {owner} on this host (its status.json); "
            f"wait for it to end or stop it (kill {owner}) first. If that process is not this "
            "run's, delete the folder's status.json."
        )
    if cfg.resume == "auto":
        if not os.path.isfile(files.checkpoint):
            # a run killed before its first checkpoint: start it over, forgetting that start
            for stale in (files.metrics, files.status, files.provenance):
                if os.path.isfile(stale):
                    os.remove(stale)
            return RunStart(files, resume=False)
        check_resume_config(load_saved_config(files.config), cfg)
        status = read_status(files.status) or {}
        done = status.get("state") == "finished" and status.get("env_steps", 0) >= cfg.total_frames
        if done:
            return RunStart(files, resume=True, finished=True)
        checkpoint = load_run_checkpoint(files.checkpoint)  # a refusal writes nothing
        return RunStart(files, resume=True, checkpoint=checkpoint)
    if cfg.resume:
        if not os.path.isfile(files.checkpoint):  # never run there, or killed before epoch 1
            raise RunError(
                f"resume=true, but {files.run_dir} has no checkpoint.pt to resume from; start "
                "without resume=true (after deleting the folder, if it holds a metrics.csv), or "
                "choose another run_dir."
            )
        check_resume_config(load_saved_config(files.config), cfg)
        checkpoint = load_run_checkpoint(files.checkpoint)  # a refusal writes nothing
        return RunStart(files, resume=True, checkpoint=checkpoint)
    if os.path.exists(files.checkpoint):
        raise RunError(
            f"{files.run_dir} already holds a run (checkpoint.pt); pass resume=true to continue it "
            "(with a larger total_frames to extend a finished one), or delete it, or choose "
            "another run_dir."
        )
    elif os.path.exists(files.metrics):
        raise RunError(
            f"{files.run_dir} holds the metrics of a run that stopped before its first checkpoint, "
            "so there is nothing to resume; delete it or choose another run_dir."
        )
    return RunStart(files, resume=False)


def _write_start(cfg: DictConfig, start: RunStart) -> RunStart:
    try:
        os.makedirs(start.files.run_dir, exist_ok=True)
        write_config(cfg, start.files.config)
    except OSError as err:
        raise RunError(
            f"cannot write to run_dir={start.files.run_dir}: {err.strerror or err}."
        ) from None
    return start


def _check_folder_path(run_dir: str) -> None:
    # A file at run_dir or at any folder above it: makedirs would fail with a bare errno.
    path = os.path.abspath(run_dir)
    while True:
        if os.path.exists(path) and not os.path.isdir(path):
            where = "is a file" if path == os.path.abspath(run_dir) else f"is below the file {path}"
            raise RunError(f"run_dir={run_dir} {where}; choose a folder path.")
        parent = os.path.dirname(path)
        if parent == path:
            return
        path = parent


def write_config(cfg: DictConfig, path: str) -> None:
    """``OmegaConf.save`` to ``path + '.tmp'``, fsync, then rename over ``path``."""
    _write_atomically(path, OmegaConf.to_yaml(cfg, resolve=True))


def _write_atomically(path: str, text: str) -> None:
    tmp = path + ".tmp"
    try:
        with open(tmp, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError:  # a full disk: no stray temporary file, the old file stays
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


class RunStatus:
    """``status.json`` of a run: ``running`` (with the last checkpoint's env step), ``finished`` or
    ``failed`` (with the error), plus who runs it (host, pid), so that a sweep's view can tell a
    live run from a killed one. Written atomically: a reader never sees half a file."""

    def __init__(self, files: RunFiles, cfg: DictConfig) -> None:
        self.path = files.status
        self.info = dict(
            algorithm=cfg.algorithm.name,
            task=cfg.task.name,
            seed=cfg.seed,
            total_frames=cfg.total_frames,
            host=socket.gethostname(),
            pid=os.getpid(),
        )
        self.env_steps = 0
        self.terminated_by: str | None = None  # set by stop_on_sigterm()'s handler
        self._deferring = 0

    @property
    def deferring(self) -> bool:
        """Whether a :meth:`deferred_stop` block is under way."""
        return self._deferring > 0

    def raise_if_terminated(self) -> None:
        if self.terminated_by is not None:
            raise Terminated(f"stopped by {self.terminated_by}")

    def stop(self, signal_name: str) -> None:
        """What a SIGTERM does: stop the run here, or at the end of a :meth:`deferred_stop`."""
        self.terminated_by = signal_name
        if not self._deferring:
            self.raise_if_terminated()

    @contextmanager
    def deferred_stop(self) -> Iterator[None]:
        """A SIGTERM during the block stops the run when the block ends, not inside it: for the
        writes that must not be cut in half (a CSV row and its count, a checkpoint)."""
        self._deferring += 1
        try:
            yield
        finally:
            self._deferring -= 1
        if not self._deferring:
            self.raise_if_terminated()

    def write(self, state: str, env_steps: int | None = None, error: str | None = None) -> None:
        if env_steps is not None:
            self.env_steps = env_steps
        fields = dict(state=state, env_steps=self.env_steps, **self.info, updated=time.time())
        if error is not None:
            fields["error"] = error
        _write_atomically(self.path, json.dumps(fields, indent=1) + "\n")


class Terminated(BaseException):
    """SIGTERM (``kill``, a cluster's preemption or time limit) as an exception, so that the run's
    status says so; like every other stop, it leaves the last checkpoint to resume from."""


@contextmanager
def stop_on_sigterm(statuses: Sequence[RunStatus]) -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` at once, from the handler, wherever the runs of
    ``statuses`` are (one, or the seeds stacked in one process: a signal stops them all), except
    while one of them is inside :meth:`RunStatus.deferred_stop` (then at that block's end): a
    cluster sends SIGKILL soon after SIGTERM (SLURM's default: 30 s), and a model-training round
    can take minutes. Stopping mid-phase loses nothing: a resume redoes everything after the last
    checkpoint."""
    pid = os.getpid()

    def note(signum: int, frame: object) -> None:
        if os.getpid() != pid:  # a forked worker (a collector's): just end
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        name = signal.Signals(signum).name
        for status in statuses:
            status.terminated_by = name
        if not any(status.deferring for status in statuses):
            raise Terminated(f"stopped by {name}")

    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, note) if in_main else None
    try:
        yield
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)


@contextmanager
def recorded(status: RunStatus, *, signals: bool = True) -> Iterator[RunStatus]:
    """``running`` on entry; ``finished`` on a clean exit; ``failed`` with the error's first line
    if anything raises. With ``signals``, a SIGTERM stops the run (:func:`stop_on_sigterm`); runs
    that share a process pass ``signals=False`` and share one handler instead. A SIGKILL leaves
    ``running``: the sweep status then finds the pid gone.
    """
    with stop_on_sigterm([status]) if signals else nullcontext():
        status.write("running")
        try:
            yield status
        except BaseException as err:
            # Raised from a handler, Terminated (or submitit's requeue exit) can come out of
            # library code as another error (a context manager's exit that fails on it): after
            # a SIGTERM, the signal is the cause; after an exit, the exit.
            cause = (
                exit_within(err)
                if status.terminated_by is None
                else Terminated(f"stopped by {status.terminated_by}")
            )
            try:
                status.write("failed", error=f"{type(cause).__name__}: {cause}".splitlines()[0])
            except OSError:  # a full disk cannot take the status either: the error still says why
                pass
            if cause is err:
                raise
            raise cause from err
    status.write("finished")


def read_status(path: str) -> dict[str, Any] | None:
    """The fields of a ``status.json``, or ``None`` if it is missing or unreadable."""
    try:
        with open(path) as f:
            status = json.load(f)
    except (OSError, ValueError):
        return None
    return status if isinstance(status, dict) else None


def load_saved_config(path: str) -> DictConfig:
    """The config a run was started with; a missing, empty or unreadable file is a :class:`RunError`."""
    what_to_do = "the run cannot be checked for resuming; start a new run_dir"
    if not os.path.isfile(path):
        raise RunError(f"{path} is missing; {what_to_do}.")
    try:
        saved = OmegaConf.load(path)
    except (yaml.YAMLError, ValueError, UnicodeDecodeError) as err:
        first_line = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise RunError(f"{path} is not valid YAML ({first_line}); {what_to_do}.") from None
    if not isinstance(saved, DictConfig) or len(saved) == 0:
        raise RunError(f"{path} is empty; {what_to_do}.")
    for key, before in ADDED_KEYS.items():
        parent, _, leaf = key.rpartition(".")
        node = OmegaConf.select(saved, parent) if parent else saved
        if isinstance(node, DictConfig) and leaf not in node:  # no model group: no model key
            node[leaf] = before
    return saved


def load_run_checkpoint(path: str) -> dict[str, Any]:
    """:func:`~torchrl_cvae.utils.load_checkpoint`, with a corrupt file a :class:`RunError`."""
    try:
        return load_checkpoint(path)
    except CorruptCheckpointError as err:
        raise RunError(
            f"{err} The run cannot resume; delete {os.path.dirname(path) or '.'} and start anew, "
            "or choose another run_dir."
        ) from None


def _flat(tree: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out |= _flat(value, f"{prefix}{key}.")
        else:
            out[f"{prefix}{key}"] = value
    return out


def check_resume_config(saved: DictConfig, current: DictConfig) -> None:
    """A resumed run must use the config it started with, but for :data:`RESUMABLE_KEYS`."""
    a = _flat(OmegaConf.to_container(saved, resolve=True))
    b = _flat(OmegaConf.to_container(current, resolve=True))
    missing = object()
    changed = sorted(
        k
        for k in set(a) | set(b)
        if k not in RESUMABLE_KEYS and a.get(k, missing) != b.get(k, missing)
    )
    if changed:
        shown = ", ".join(
            f"{k}={b.get(k, '<absent>')!r} (saved: {a.get(k, '<absent>')!r})" for k in changed
        )
        raise RunError(
            f"resume: the config differs from the saved run's: {shown}. Resume with the saved "
            "values (override them on the command line) or start a new run_dir."
        )
