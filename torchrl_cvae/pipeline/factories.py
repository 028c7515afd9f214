"""The loop's plumbing, built from the config by small ``make_*`` factories: the real envs,
evaluation, the replay buffers, the collector, the CSV columns and the W&B logger. With
:mod:`~torchrl_cvae.pipeline.recipes`, the only place that reads the config."""

from __future__ import annotations

import math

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
