"""The config schema of the training pipeline: one dataclass per config section, and the checks
of each optional part's values.

Values live in the YAML tree (``torchrl_cvae/pipeline/conf/``), each in exactly one file; these
dataclasses hold only the types (every field is ``MISSING``). The optional parts (``model``,
``policy``, ``adaptation``, ``gate``) are typed by their ``name`` through the registries of
:mod:`torchrl_cvae.pipeline.recipes`, which pair each schema with its builder and its checks
(the ``check_*`` functions below); :func:`torchrl_cvae.pipeline.config.validate` applies them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from omegaconf import MISSING, DictConfig, OmegaConf

from torchrl_cvae.pipeline.registry import ConfigError


@dataclass
class TaskConfig:
    name: str = MISSING
    max_episode_steps: int | None = MISSING
    target_entropy: float = MISSING
    utd_ratio: int = MISSING
    model_free_utd_ratio: int = MISSING
    init_random_frames: int = MISSING
    epoch_length: int = MISSING
    model_train_freq: int = MISSING
    rollout_schedule: list[int] = MISSING


@dataclass
class AlgorithmConfig:
    name: str = MISSING


@dataclass
class _ModelRoundConfig:
    # What both world models' configs hold: the model-training round and its early stopping.
    name: str = MISSING
    normalize_targets: bool = MISSING
    lr: float = MISSING
    batch_size: int = MISSING
    holdout_ratio: float = MISSING
    max_holdout: int = MISSING
    max_epochs: int = MISSING
    patience: int = MISSING
    min_improvement: float = MISSING
    bound_coeff: float = MISSING
    compile: bool = MISSING


@dataclass
class CVAEModelConfig(_ModelRoundConfig):
    latent_dim: int | None = MISSING
    encoder_cells: list[int] = MISSING
    prior_cells: list[int] = MISSING
    decoder_cells: list[int] = MISSING
    weight_decay: float = MISSING
    early_stopping_metric: str = MISSING
    distill: bool = MISSING
    finetune_nll: bool = MISSING
    kl_coeff: float = MISSING
    num_samples: int = MISSING


@dataclass
class EnsembleModelConfig(_ModelRoundConfig):
    num_members: int = MISSING
    num_elites: int = MISSING
    num_cells: list[int] = MISSING
    weight_decays: list[float] = MISSING
    rollout_mode: str = MISSING
    bootstrap: bool = MISSING


@dataclass
class MMDConfig:
    name: str = MISSING
    steps: int = MISSING
    batch_size: int = MISSING
    lr: float = MISSING
    beta1: float = MISSING
    coeff: float = MISSING
    bandwidths: list[float] = MISSING
    stop_epoch: int | None = MISSING
    feature: str = MISSING
    update: str = MISSING


@dataclass
class _GateConfig:
    # What both rollout gates' configs hold.
    name: str = MISSING
    signal: str | None = MISSING
    draws: int = MISSING


@dataclass
class MACURAGateConfig(_GateConfig):
    xi: float = MISSING
    zeta: float = MISSING
    history: int = MISSING


@dataclass
class M2ACGateConfig(_GateConfig):
    pass


@dataclass
class _PolicyConfig:
    # What both policy learners' configs hold.
    name: str = MISSING
    num_cells: list[int] = MISSING
    lr: float = MISSING
    gamma: float = MISSING
    tau: float = MISSING
    batch_size: int = MISSING


@dataclass
class SACConfig(_PolicyConfig):
    alpha_init: float = MISSING


@dataclass
class DDPGConfig(_PolicyConfig):
    noise_sigma: float = MISSING


@dataclass
class RolloutConfig:
    batch_size: int = MISSING
    retain_epochs: int = MISSING
    real_ratio: float = MISSING


@dataclass
class LoggerConfig:
    backend: str = MISSING
    project: str = MISSING
    mode: str = MISSING


@dataclass
class RunConfig:
    task: TaskConfig = MISSING
    algorithm: AlgorithmConfig = MISSING
    policy: Any = MISSING  # typed by policy.name: recipes.POLICIES
    model: Any = None  # typed by model.name: recipes.WORLD_MODELS; None: model-free
    adaptation: Any = None  # typed by adaptation.name: recipes.ADAPTERS; None: none
    rollout: RolloutConfig | None = None
    gate: Any = None  # typed by gate.name: recipes.GATES; None: ungated rollouts
    logger: LoggerConfig = MISSING
    seed: int = MISSING
    seeds: list[int] | None = MISSING  # several seeds' runs stacked in one process
    stack_updates: bool = MISSING
    device: str = MISSING
    total_frames: int = MISSING
    frames_per_batch: int = MISSING
    num_collectors: int = MISSING
    eval_every: int = MISSING
    eval_episodes: int = MISSING
    checkpoint_every_epochs: int = MISSING
    keep_checkpoints_at: list[int] = MISSING
    resume: Any = MISSING  # true | false | "auto"
    run_dir: str = MISSING
    variant: str | None = MISSING
    max_consecutive_nonfinite: int = MISSING
    max_nonfinite_env_steps: int = MISSING
    progress: bool = MISSING
    compile: bool = MISSING
    precision: str = MISSING
    threads: int | None = MISSING


# ------------------------------------------------------------------------------- value checks


def choice(key: str, value: Any, allowed) -> None:
    """``value`` is one of ``allowed``."""
    if value not in allowed:
        raise ConfigError(f"{key}={value!r} is not allowed; choose one of {sorted(allowed)}.")


def at_least(typed: DictConfig, minimum: float, *keys: str) -> None:
    """Each of ``keys`` (dotted paths) is ``>= minimum``."""
    for key in keys:
        value = OmegaConf.select(typed, key)
        if value < minimum:
            raise ConfigError(f"{key}={value} must be >= {minimum}.")


def positive(typed: DictConfig, *keys: str) -> None:
    """Each of ``keys`` is ``> 0``."""
    for key in keys:
        value = OmegaConf.select(typed, key)
        if not value > 0:
            raise ConfigError(f"{key}={value} must be > 0.")


def layer_widths(typed: DictConfig, *keys: str) -> None:
    """Each of ``keys`` is a list of layer widths ``>= 1``."""
    for key in keys:
        values = list(OmegaConf.select(typed, key))
        if any(width < 1 for width in values):
            raise ConfigError(f"{key}={values}: every layer width must be >= 1.")


def check_cvae(typed: DictConfig) -> None:
    """The CVAE world model's values."""
    model = typed.model
    choice("model.early_stopping_metric", model.early_stopping_metric, {"mse", "loss"})
    at_least(typed, 1, "model.num_samples")
    at_least(typed, 0, "model.weight_decay", "model.kl_coeff")
    layer_widths(typed, "model.encoder_cells", "model.prior_cells", "model.decoder_cells")
    if model.latent_dim is not None:
        at_least(typed, 1, "model.latent_dim")


def check_ensemble(typed: DictConfig) -> None:
    """The probabilistic ensemble's values."""
    model = typed.model
    choice("model.rollout_mode", model.rollout_mode, {"sampled", "all"})
    at_least(typed, 1, "model.num_members")
    layer_widths(typed, "model.num_cells")
    if not 1 <= model.num_elites <= model.num_members:
        raise ConfigError(
            f"model.num_elites={model.num_elites} must be in [1, model.num_members="
            f"{model.num_members}]."
        )
    if len(model.weight_decays) != len(model.num_cells) + 1 or min(model.weight_decays) < 0:
        raise ConfigError(
            f"model.weight_decays={list(model.weight_decays)} must hold one value >= 0 per "
            f"layer: {len(model.num_cells) + 1} for model.num_cells={list(model.num_cells)}."
        )


def check_sac(typed: DictConfig) -> None:
    """SAC's own values."""
    at_least(typed, 0, "policy.alpha_init")


def check_ddpg(typed: DictConfig) -> None:
    """DDPG's own values."""
    at_least(typed, 0, "policy.noise_sigma")


def check_mmd(typed: DictConfig) -> None:
    """MMD adaptation's values."""
    adaptation = typed.adaptation
    choice("adaptation.feature", adaptation.feature, {"mean", "sample"})
    choice("adaptation.update", adaptation["update"], {"prior", "prior_and_encoder"})
    at_least(typed, 1, "adaptation.batch_size")
    at_least(typed, 0, "adaptation.steps", "adaptation.coeff")
    positive(typed, "adaptation.lr")
    if not adaptation.bandwidths or min(adaptation.bandwidths) <= 0:
        raise ConfigError(
            f"adaptation.bandwidths={list(adaptation.bandwidths)} must be a non-empty list of "
            "positive numbers."
        )


def check_macura(typed: DictConfig) -> None:
    """MACURA's gate values."""
    positive(typed, "gate.xi")
    at_least(typed, 1, "gate.history")
    if not 0.0 < typed.gate.zeta <= 100.0:
        raise ConfigError(f"gate.zeta={typed.gate.zeta} must be in (0, 100].")
