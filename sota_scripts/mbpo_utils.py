"""The loop's plumbing for ``cvae_mbpo.py``: envs, collector, buffers, evaluation, cadence, the
loop's state and its CSV row, checkpoints. With ``algorithms.py``, the only place that reads the
config (through small ``make_*`` factories)."""

from __future__ import annotations

import copy
import math
import time
from collections import defaultdict
from contextlib import contextmanager

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictModuleBase
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import DoubleToFloat, GymEnv, RewardSum, StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_cvae.envs import NonFiniteGuard, get_task

# ----------------------------------------------------------------------------- environments


def make_env(cfg: DictConfig, seed: int, device: torch.device) -> TransformedEnv:
    """The real env: Gymnasium's TimeLimit at ``task.max_episode_steps`` (``None``: the registered
    length; truncation, never
    termination), float32 observations, episodes truncated at a non-finite step (the step is then
    dropped from the real buffer), a step counter and the episode return."""
    env_id = get_task(cfg.task.name).env_id
    env = GymEnv(env_id, max_episode_steps=cfg.task.max_episode_steps, device=device)
    env = TransformedEnv(env, DoubleToFloat())
    env.append_transform(NonFiniteGuard())
    env.append_transform(StepCounter())
    env.append_transform(RewardSum())
    env.set_seed(seed)
    return env


@torch.no_grad()
def evaluate(env: TransformedEnv, actor, *, episodes: int, seed: int) -> dict[str, float]:
    """``episodes`` complete deterministic episodes, the i-th reset with seed ``seed + i``."""
    returns, lengths = [], []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for i in range(episodes):
            env.set_seed(seed + i)
            rollout = env.rollout(10**7, policy=actor, break_when_any_done=True)
            returns.append(rollout["next", "reward"].sum().item())
            lengths.append(rollout.shape[-1])
    mean = sum(returns) / episodes
    std = math.sqrt(sum((r - mean) ** 2 for r in returns) / episodes)
    return {
        "eval/return_mean": mean,
        "eval/return_std": std,
        "eval/episode_length": sum(lengths) / episodes,
    }


# ------------------------------------------------------------------- buffers and collector


def make_buffers(
    cfg: DictConfig, device: torch.device
) -> tuple[TensorDictReplayBuffer, TensorDictReplayBuffer | None]:
    """The real buffer keeps every real transition; the model buffer (``None`` without a world
    model) ``rollout.retain_epochs`` epochs of rollouts (MBPO's sizing, at the schedule's longest k)."""
    real = TensorDictReplayBuffer(storage=LazyTensorStorage(cfg.total_frames, device=device))
    if cfg.model is None:
        return real, None
    task, schedule = cfg.task, cfg.task.rollout_schedule
    rounds_per_epoch = max(task.epoch_length // task.model_train_freq, 1)
    model_capacity = (
        cfg.rollout.batch_size
        * max(schedule[2], schedule[3])
        * rounds_per_epoch
        * cfg.rollout.retain_epochs
    )
    model = TensorDictReplayBuffer(storage=LazyTensorStorage(model_capacity, device=device))
    return real, model


def make_collector(
    cfg: DictConfig, env: TransformedEnv, policy: TensorDictModuleBase, device: torch.device
) -> Collector:
    """TorchRL's collector: uniform-random actions for ``task.init_random_frames``, then ``policy``.

    ``num_collectors > 1`` runs that many env copies in worker processes (MultiSyncCollector).
    """
    common = dict(
        frames_per_batch=cfg.frames_per_batch,
        total_frames=cfg.total_frames,
        init_random_frames=cfg.task.init_random_frames,
        device=device,
        auto_register_policy_transforms=False,
    )
    if cfg.num_collectors == 1:
        return Collector(env, policy, **common)
    seeds = [cfg.seed + 1000 * (i + 1) for i in range(cfg.num_collectors)]
    makers = [(lambda s=s: make_env(cfg, s, device)) for s in seeds]
    return Collector(makers, policy, num_collectors=cfg.num_collectors, sync=True, **common)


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
    def __call__(self, phase: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[phase] += time.perf_counter() - start

    def pop(self) -> dict[str, float]:
        out = {f"time/{k}": v for k, v in self.seconds.items()}
        self.seconds = defaultdict(float)
        return out


# ------------------------------------------------------------------------------- logging

PHASES = ("env", "model_train", "rollout", "adapt", "policy", "eval")
#: The columns every run writes; a recipe's parts add theirs (:func:`csv_columns`). ``time/*``,
#: ``wall_time`` and ``model/seconds`` are seconds; every other column is a deterministic function
#: of the seed and the config on CPU.
BASE_COLUMNS = (
    "env_steps",
    "epoch",
    "eval/return_mean",
    "eval/return_std",
    "eval/episode_length",
    "train/episode_return",
    "train/nonfinite_env_steps",
    "policy/updates",
    "policy/skipped_updates",
)
MODEL_LOOP_COLUMNS = (
    "model/rounds",
    "model/rollout_length",
    "model/buffer_size",
    "model/nonfinite_predictions",
)
TIME_COLUMNS = (*(f"time/{p}" for p in PHASES), "wall_time", "model/seconds")


def csv_columns(recipe) -> tuple[str, ...]:
    """The CSV columns of ``recipe``'s run: the base ones, its parts' metrics, then the times."""
    model = MODEL_LOOP_COLUMNS if recipe.has_world_model else ()
    parts = tuple(c for c in recipe.metric_columns if c not in TIME_COLUMNS)
    return (*BASE_COLUMNS, *parts, *model, *TIME_COLUMNS)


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


def check_consecutive_skips(updater, limit: int, checkpoint: str) -> None:
    if updater.consecutive_skips >= limit:
        raise FloatingPointError(
            f"{updater.consecutive_skips} policy updates in a row had non-finite losses or "
            f"gradients (max_consecutive_nonfinite={limit}); the last checkpoint ({checkpoint}) "
            "holds the last finite state."
        )


def check_nonfinite_env_steps(count: int, limit: int, checkpoint: str) -> None:
    if count > limit:
        raise FloatingPointError(
            f"the real env returned {count} non-finite transitions (max_nonfinite_env_steps="
            f"{limit}); check the simulator and its wrappers. The last checkpoint ({checkpoint}) "
            "holds the state before."
        )


def make_wandb_logger(cfg: DictConfig, run_dir: str):
    """TorchRL's W&B logger (``logger.backend=wandb``), offline unless ``logger.mode=online``."""
    from torchrl.record.loggers import get_logger

    return get_logger(
        "wandb",
        logger_name=run_dir,
        experiment_name="_".join(
            str(part)
            for part in (
                cfg.task.name,
                cfg.algorithm.name,
                cfg.gate and cfg.gate.name,
                cfg.variant,
                f"s{cfg.seed}",
            )
            if part is not None
        ),
        wandb_kwargs=dict(
            mode=cfg.logger.mode,
            project=cfg.logger.project,
            config=OmegaConf.to_container(cfg, resolve=True),
        ),
    )


# ---------------------------------------------------------------------------- checkpoints


def run_state(*, loop: LoopState, parts: dict, real_rb, model_rb, collector, metrics_csv) -> dict:
    """Everything a resumed run needs to continue exactly (single-process collection): the loop's
    state, every part's ``state_dict``, the buffers, the collector, the RNG and the CSV's length."""
    from torchrl_cvae.envs.gym_state import get_gym_env_state
    from torchrl_cvae.utils import get_rng_state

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
    import warnings

    from torchrl_cvae.envs.gym_state import set_gym_env_state
    from torchrl_cvae.utils import set_rng_state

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
