"""The training loop's state: its cadence (named checks in real env steps), the phase timer, the
counters and accumulators of the next CSV row, and the whole run's state for an exact resume."""

from __future__ import annotations

import copy
import time
import warnings
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager

from omegaconf import DictConfig
from torchrl.collectors import Collector
from torchrl.data import TensorDictReplayBuffer

from torchrl_cvae.envs.gym_state import get_gym_env_state, set_gym_env_state
from torchrl_cvae.utils import get_rng_state, set_rng_state

# ------------------------------------------------------------------------ cadence and timing


class Cadence:
    """Named checks of the training loop, all in real env steps."""

    def __init__(self, cfg: DictConfig) -> None:
        self.init_random_frames = cfg.task.init_random_frames
        self.model_train_freq = cfg.task.model_train_freq
        self.epoch_length = cfg.task.epoch_length
        self.eval_every = cfg.eval_every
        self.checkpoint_every_epochs = cfg.checkpoint_every_epochs
        self.adapt_stop_epoch = cfg.adaptation.stop_epoch if cfg.adaptation is not None else None

    def should_train_model(self, env_steps: int) -> bool:
        return env_steps >= self.init_random_frames and env_steps % self.model_train_freq == 0

    def should_update_policy(self, env_steps: int) -> bool:
        return env_steps >= self.init_random_frames

    def should_adapt(self, epoch: int) -> bool:
        return self.adapt_stop_epoch is None or epoch < self.adapt_stop_epoch

    def should_evaluate(self, env_steps: int) -> bool:
        return env_steps % self.eval_every == 0

    def epoch(self, env_steps: int) -> int:
        return env_steps // self.epoch_length

    def should_checkpoint(self, env_steps: int) -> bool:
        every = self.checkpoint_every_epochs
        return every > 0 and env_steps % (every * self.epoch_length) == 0


class PhaseTimer:
    """Seconds per named phase since the last :meth:`pop`."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)

    @contextmanager
    def __call__(self, phase: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[phase] += time.perf_counter() - start

    def add(self, phase: str, seconds: float) -> None:
        """``seconds`` more for ``phase``: a lane's share of a phase that ran for several."""
        self.seconds[phase] += seconds

    def pop(self) -> dict[str, float]:
        out = {f"time/{k}": v for k, v in self.seconds.items()}
        self.seconds = defaultdict(float)
        return out


class LoopState:
    """The loop's counters and what it accumulates towards the next CSV row, checkpointed whole:
    a run resumed from a checkpoint between two rows writes the same next row as one that never
    stopped."""

    def __init__(self) -> None:
        self.env_steps = self.policy_updates = self.model_rounds = 0
        self.nonfinite_predictions = self.nonfinite_env_steps = 0
        self.wall_time = 0.0
        self.episode_return = float("nan")
        self.model_metrics: dict[str, float] = {}
        self.policy_sums: dict[str, float] = {}
        self.policy_count = 0

    def add_policy_metrics(self, out, keys: tuple[str, ...]) -> None:
        if not out["skipped"]:
            for key in keys:
                self.policy_sums[key] = self.policy_sums.get(key, 0.0) + float(out[key])
            self.policy_count += 1

    def pop_row(self, *, epoch: int, updater, model_rb) -> dict[str, float]:
        """The loop's part of the next CSV row; resets the per-row accumulators."""
        row = {
            "env_steps": self.env_steps,
            "epoch": epoch,
            "train/episode_return": self.episode_return,
            "train/nonfinite_env_steps": self.nonfinite_env_steps,
            "policy/updates": self.policy_updates,
            "policy/skipped_updates": updater.skipped_updates,
            "wall_time": self.wall_time,
            **{f"policy/{k}": v / self.policy_count for k, v in self.policy_sums.items()},
        }
        if model_rb is not None:
            row.update(
                {
                    "model/rounds": self.model_rounds,
                    "model/buffer_size": len(model_rb),
                    "model/nonfinite_predictions": self.nonfinite_predictions,
                    **{f"model/{k}": v for k, v in self.model_metrics.items()},
                }
            )
        self.policy_sums, self.policy_count = {}, 0
        return row

    def state_dict(self) -> dict:
        return copy.deepcopy(vars(self))

    def load_state_dict(self, state: dict) -> None:
        vars(self).update(copy.deepcopy(state))


# ---------------------------------------------------------------------------- checkpoints


def run_state(*, loop: LoopState, parts: dict, real_rb, model_rb, collector, metrics_csv) -> dict:
    """Everything a resumed run needs to continue exactly (single-process collection): the loop's
    state, every part's ``state_dict``, the buffers, the collector, the RNG and the CSV's length."""
    state = dict(
        loop=loop.state_dict(),
        parts={name: part.state_dict() for name, part in parts.items()},
        real_rb=_buffer_state(real_rb),
        model_rb=_buffer_state(model_rb) if model_rb is not None else None,
        rng=get_rng_state(),
        collector=collector.state_dict(),
        csv_rows=metrics_csv.rows,
    )
    carrier = _single_process_carrier(collector)
    if carrier is not None:
        state["carrier"] = carrier.clone()
        state["env"] = get_gym_env_state(collector.env)
    return state


def _single_process_carrier(collector):
    """The collector's carried step (current observation, step count, episode return), which
    TorchRL does not serialise: torchrl 0.14's private ``_carrier``. ``None`` for a multi-process
    collector, whose workers' episodes restart on resume."""
    if not isinstance(collector, Collector):
        return None
    if not hasattr(collector, "_carrier"):
        raise RuntimeError(
            "this torchrl's Collector has no `_carrier` (renamed?): an exact resume cannot save "
            "the episode in progress. Pin the torchrl of requirements/constraints.txt."
        )
    return collector._carrier


def _buffer_state(rb: TensorDictReplayBuffer) -> dict:
    # The filled rows only (a lazily allocated storage holds uninitialised memory beyond them),
    # in storage order, plus the writer's cursor: extending a fresh buffer of the same capacity
    # with them and restoring the cursor rebuilds the same layout.
    data = rb[:].exclude("index").clone() if len(rb) else None
    return dict(
        data=data,
        writer=rb.writer.state_dict(),
        write_count=rb.write_count,
        capacity=rb.storage.max_size,
    )


def _load_buffer_state(rb: TensorDictReplayBuffer, state: dict) -> None:
    if state["data"] is not None:
        rb.extend(state["data"])
    if rb.storage.max_size == state["capacity"]:
        rb.writer.load_state_dict(state["writer"])
    elif len(rb) < state["write_count"]:
        # A resized buffer (the real one grows with total_frames) continues after its rows,
        # which is only the same history if the old buffer had never wrapped around.
        raise ValueError(
            f"cannot resume a buffer that wrapped around ({state['write_count']} writes "
            f"into {state['capacity']} rows) with a new capacity of {rb.storage.max_size}."
        )


def restore_run_state(
    state: dict, *, loop: LoopState, parts: dict, real_rb, model_rb, collector, metrics_csv
) -> None:
    """Inverse of :func:`run_state`, in place."""
    loop.load_state_dict(state["loop"])
    for name, part in parts.items():
        part.load_state_dict(state["parts"][name])
    _load_buffer_state(real_rb, state["real_rb"])
    if model_rb is not None:
        _load_buffer_state(model_rb, state["model_rb"])
    collector.load_state_dict(state["collector"])
    if "carrier" in state:
        carrier = _single_process_carrier(collector)  # raises if the attribute is gone
        if carrier is not None:
            collector._carrier = state["carrier"]
            set_gym_env_state(collector.env, state["env"])
    else:
        warnings.warn(
            "resuming a multi-process collection: the episodes in progress restart, so the run "
            "continues close to, but not exactly as, an uninterrupted one.",
            RuntimeWarning,
            stacklevel=2,
        )
    metrics_csv.truncate(state["csv_rows"])
    set_rng_state(state["rng"])
