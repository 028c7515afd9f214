"""The config schema of ``cvae_mbpo.py``: types, allowed values and checks, applied before any work.

``validate(cfg)`` merges the composed Hydra config into the structured schema below, so an unknown
key or a wrong type stops the run with the key's full name, and then checks the values (positive
budgets, ratios in [0, 1], known task, divisibility of the cadences) with messages that name the
key and what is allowed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException

from torchrl_cvae.envs.tasks import TASKS
from torchrl_cvae.envs.termination import get_termination_fn


class ConfigError(ValueError):
    """A config value that cannot run; the message names the key and the allowed values."""


@dataclass
class TaskConfig:
    name: str = "inverted_pendulum"
    env_id: str = "InvertedPendulum-v5"
    observation_dim: int = 4
    action_dim: int = 1
    default_max_episode_steps: int = 1000
    max_episode_steps: int = 150
    termination_fn: str | None = None
    target_entropy: float = -1.0
    utd_ratio: int = 10
    init_random_frames: int = 500
    epoch_length: int = 250
    model_train_freq: int = 250
    rollout_schedule: list[int] = field(default_factory=lambda: [1, 15, 1, 1])


@dataclass
class AlgorithmConfig:
    name: str = "cvae_mbpo"
    mmd_adaptation: bool = True


@dataclass
class MMDConfig:
    steps: int = 50
    lr: float = 1e-4
    beta1: float = 0.5
    coeff: float = 1.0
    feature: str = "mean"
    update: str = "prior"
    bandwidths: list[float] = field(default_factory=list)
    stop_epoch: int | None = None


@dataclass
class ModelConfig:
    latent_dim: int | None = None
    encoder_cells: list[int] = field(default_factory=lambda: [200, 200, 200])
    prior_cells: list[int] = field(default_factory=lambda: [200, 200, 200])
    decoder_cells: list[int] = field(default_factory=lambda: [200, 200])
    normalize_targets: bool = True
    lr: float = 1e-3
    weight_decay: float = 0.0
    batch_size: int = 256
    holdout_ratio: float = 0.2
    max_holdout: int = 5000
    max_epochs: int = 100
    patience: int = 5
    min_improvement: float = 0.01
    early_stopping_metric: str = "mse"
    distill: bool = True
    finetune_nll: bool = True
    kl_coeff: float = 1.0
    num_samples: int = 1
    bound_coeff: float = 0.01
    mmd: MMDConfig = field(default_factory=MMDConfig)


@dataclass
class SACConfig:
    num_cells: list[int] = field(default_factory=lambda: [256, 256])
    lr: float = 3e-4
    gamma: float = 0.99
    tau: float = 5e-3
    batch_size: int = 256
    real_ratio: float = 0.05
    alpha_init: float = 1.0
    utd_ratio: int = 10
    target_entropy: float = -1.0


@dataclass
class RolloutConfig:
    batch_size: int = 100_000
    schedule: list[int] = field(default_factory=lambda: [1, 15, 1, 1])
    retain_epochs: int = 1
    model_train_freq: int = 250
    epoch_length: int = 250
    init_random_frames: int = 500


@dataclass
class LoggerConfig:
    backend: str = "csv"
    project: str = "torchrl_cvae"
    mode: str = "offline"


@dataclass
class RunConfig:
    task: TaskConfig = field(default_factory=TaskConfig)
    algorithm: AlgorithmConfig = field(default_factory=AlgorithmConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    sac: SACConfig = field(default_factory=SACConfig)
    rollout: RolloutConfig = field(default_factory=RolloutConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    seed: int = 0
    device: str = "cpu"
    total_frames: int = 7500
    frames_per_batch: int = 10
    num_collectors: int = 1
    eval_every: int = 250
    eval_episodes: int = 5
    checkpoint_every_epochs: int = 4
    resume: bool = False
    run_dir: str = "runs"
    max_consecutive_nonfinite: int = 100
    max_nonfinite_env_steps: int = 100
    progress: bool = True
    compile: bool = True


def _choice(key: str, value: Any, allowed) -> None:
    if value not in allowed:
        raise ConfigError(f"{key}={value!r} is not allowed; choose one of {sorted(allowed)}.")


def _at_least(key: str, value: float, minimum: float) -> None:
    if value < minimum:
        raise ConfigError(f"{key}={value} must be >= {minimum}.")


def _multiple(key: str, value: int, base_key: str, base: int) -> None:
    if value % base:
        raise ConfigError(f"{key}={value} must be a multiple of {base_key}={base}.")


def validate(cfg: DictConfig) -> DictConfig:
    """Return ``cfg`` merged into the schema, or raise :class:`ConfigError` naming the bad key."""
    try:
        hydra_free = OmegaConf.masked_copy(cfg, [k for k in cfg.keys() if k != "hydra"])
        typed = OmegaConf.merge(OmegaConf.structured(RunConfig), hydra_free)
        OmegaConf.resolve(typed)
    except ConfigKeyError as err:
        parent = err.full_key.rpartition(".")[0]
        schema = OmegaConf.structured(RunConfig)
        allowed = sorted((OmegaConf.select(schema, parent) if parent else schema).keys())
        raise ConfigError(
            f"unknown key {err.full_key!r}; the keys of {parent or 'the config'} are {allowed}."
        ) from None
    except OmegaConfBaseException as err:
        raise ConfigError(f"{err.full_key}: {err.msg}") from None

    _choice("task.name", typed.task.name, set(TASKS))
    if typed.task.env_id != TASKS[typed.task.name].env_id:
        raise ConfigError(
            f"task.env_id={typed.task.env_id!r} does not match task {typed.task.name!r} "
            f"({TASKS[typed.task.name].env_id!r})."
        )
    try:
        get_termination_fn(typed.task.termination_fn)
    except ValueError as err:
        raise ConfigError(f"task.termination_fn: {err}") from None
    _choice("algorithm.name", typed.algorithm.name, {"cvae_mbpo", "cvae_no_adapt"})
    _choice("device", typed.device, {"cpu", "cuda", "auto"})
    _choice("logger.backend", typed.logger.backend, {"csv", "wandb"})
    _choice("logger.mode", typed.logger.mode, {"online", "offline"})
    _choice("model.early_stopping_metric", typed.model.early_stopping_metric, {"mse", "loss"})
    _choice("model.mmd.feature", typed.model.mmd.feature, {"mean", "sample"})
    _choice("model.mmd.update", typed.model.mmd["update"], {"prior", "prior_and_encoder"})
    for key in (
        "total_frames",
        "frames_per_batch",
        "num_collectors",
        "eval_every",
        "eval_episodes",
        "max_consecutive_nonfinite",
        "task.max_episode_steps",
        "task.epoch_length",
        "task.model_train_freq",
        "sac.batch_size",
        "sac.utd_ratio",
        "model.batch_size",
        "model.max_epochs",
        "model.patience",
        "model.num_samples",
        "rollout.batch_size",
        "rollout.retain_epochs",
    ):
        _at_least(key, OmegaConf.select(typed, key), 1)
    for key in (
        "checkpoint_every_epochs",
        "max_nonfinite_env_steps",
        "task.init_random_frames",
        "model.mmd.steps",
        "model.weight_decay",
        "model.min_improvement",
        "model.kl_coeff",
        "model.bound_coeff",
        "sac.alpha_init",
    ):
        _at_least(key, OmegaConf.select(typed, key), 0)
    _at_least("model.max_holdout", typed.model.max_holdout, 2)  # one batch to fit, one to score
    if typed.model.latent_dim is not None:
        _at_least("model.latent_dim", typed.model.latent_dim, 1)
    for key in ("model.encoder_cells", "model.prior_cells", "model.decoder_cells", "sac.num_cells"):
        widths = list(OmegaConf.select(typed, key))
        if any(width < 1 for width in widths):
            raise ConfigError(f"{key}={widths}: every layer width must be >= 1.")
    if typed.total_frames < typed.task.init_random_frames:
        raise ConfigError(
            f"total_frames={typed.total_frames} must be >= task.init_random_frames="
            f"{typed.task.init_random_frames}: the run would end before the policy is trained."
        )
    if typed.total_frames < typed.eval_every:
        raise ConfigError(
            f"total_frames={typed.total_frames} must be >= eval_every={typed.eval_every}: the run "
            "would end before its first evaluation, with an empty metrics.csv."
        )
    for key in ("sac.lr", "model.lr", "model.mmd.lr", "sac.tau"):
        if not OmegaConf.select(typed, key) > 0:
            raise ConfigError(f"{key}={OmegaConf.select(typed, key)} must be > 0.")
    if not 0.0 <= typed.sac.real_ratio <= 1.0:
        raise ConfigError(f"sac.real_ratio={typed.sac.real_ratio} must be in [0, 1].")
    if not 0.0 < typed.sac.gamma <= 1.0:
        raise ConfigError(f"sac.gamma={typed.sac.gamma} must be in (0, 1].")
    if not 0.0 < typed.model.holdout_ratio < 1.0:
        raise ConfigError(f"model.holdout_ratio={typed.model.holdout_ratio} must be in (0, 1).")
    schedule = list(typed.rollout.schedule)
    if len(schedule) != 4 or schedule[2] < 1 or schedule[3] < 1 or schedule[1] < schedule[0]:
        raise ConfigError(
            f"rollout.schedule={schedule} must be [epoch_a, epoch_b, k_a, k_b] with "
            "epoch_a <= epoch_b and k_a, k_b >= 1."
        )
    fpb = typed.frames_per_batch
    _multiple("eval_every", typed.eval_every, "frames_per_batch", fpb)
    _multiple("task.model_train_freq", typed.task.model_train_freq, "frames_per_batch", fpb)
    _multiple("task.epoch_length", typed.task.epoch_length, "frames_per_batch", fpb)
    _multiple("task.init_random_frames", typed.task.init_random_frames, "frames_per_batch", fpb)
    _multiple("total_frames", typed.total_frames, "frames_per_batch", fpb)
    _multiple("frames_per_batch", fpb, "num_collectors", typed.num_collectors)
    return typed
