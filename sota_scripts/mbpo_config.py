"""The config schema of ``cvae_mbpo.py``: types, allowed values and checks, applied before any work.

Values live in the YAML tree (``configs/``), each in exactly one file; this module holds only their
types (every field is ``MISSING`` here) and the checks. ``validate(cfg)`` merges the composed Hydra
config into the schema, so an unknown key, a missing value or a wrong type stops the run with the
key's full name, and then checks the values (positive budgets, ratios in [0, 1], known task,
divisibility of the cadences, parts that fit together) with messages that name the key and what
is allowed.

The optional parts are typed by their ``name``: ``model`` is a :class:`CVAEModelConfig` or an
:class:`EnsembleModelConfig`, ``policy`` a :class:`SACConfig` or a :class:`DDPGConfig`,
``adaptation`` an :class:`MMDConfig`; an algorithm without a world model has no ``model``,
``adaptation`` or ``rollout`` section at all.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from omegaconf import MISSING, DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException

from torchrl_cvae.envs.tasks import TASKS
from torchrl_cvae.evaluation import (
    CVAE_GATE_SIGNAL,
    CVAE_SIGNALS,
    ENSEMBLE_GATE_SIGNAL,
    ENSEMBLE_SIGNALS,
)


class ConfigError(ValueError):
    """A config value that cannot run; the message names the key and the allowed values."""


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
    policy: Any = MISSING  # typed by policy.name: PARTS["policy"]
    model: Any = None  # typed by model.name: PARTS["model"]; None: model-free
    adaptation: Any = None  # typed by adaptation.name: PARTS["adaptation"]; None: no adaptation
    rollout: RolloutConfig | None = None
    gate: Any = None  # typed by gate.name: PARTS["gate"]; None: MBPO's ungated rollouts
    logger: LoggerConfig = MISSING
    seed: int = MISSING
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
    threads: int | None = MISSING


#: The schema of each optional part, by its ``name``.
PARTS: dict[str, dict[str, type]] = {
    "model": {"cvae": CVAEModelConfig, "ensemble": EnsembleModelConfig},
    "policy": {"sac": SACConfig, "ddpg": DDPGConfig},
    "adaptation": {"mmd": MMDConfig},
    "gate": {"macura": MACURAGateConfig, "m2ac": M2ACGateConfig},
}


def _choice(key: str, value: Any, allowed) -> None:
    if value not in allowed:
        raise ConfigError(f"{key}={value!r} is not allowed; choose one of {sorted(allowed)}.")


def _at_least(key: str, value: float, minimum: float) -> None:
    if value < minimum:
        raise ConfigError(f"{key}={value} must be >= {minimum}.")


def _multiple(key: str, value: int, base_key: str, base: int) -> None:
    if value % base:
        raise ConfigError(f"{key}={value} must be a multiple of {base_key}={base}.")


def _merge(schema: type, cfg: Any, prefix: str = "") -> DictConfig:
    """``cfg`` merged into ``schema``, with errors that name the key's full path."""
    try:
        typed = OmegaConf.merge(OmegaConf.structured(schema), cfg)
    except ConfigKeyError as err:
        full_key = f"{prefix}{err.full_key}"
        parent = full_key.rpartition(".")[0]
        base = OmegaConf.structured(schema)
        inner = parent[len(prefix) :] if prefix else parent
        allowed = sorted((OmegaConf.select(base, inner) if inner else base).keys())
        raise ConfigError(
            f"unknown key {full_key!r}; the keys of {parent or 'the config'} are {allowed}."
        ) from None
    except OmegaConfBaseException as err:
        raise ConfigError(f"{prefix}{err.full_key}: {err.msg}") from None
    return typed


def validate(cfg: DictConfig) -> DictConfig:
    """Return ``cfg`` merged into the schema, or raise :class:`ConfigError` naming the bad key."""
    hydra_free = OmegaConf.masked_copy(cfg, [k for k in cfg.keys() if k != "hydra"])
    try:
        OmegaConf.resolve(hydra_free)
    except OmegaConfBaseException as err:
        raise ConfigError(f"{err.full_key}: {err.msg}") from None
    typed = _merge(RunConfig, hydra_free)
    for part, schemas in PARTS.items():
        section = typed.get(part)
        if section is None:
            continue
        if not isinstance(section, DictConfig) or "name" not in section:
            raise ConfigError(f"{part} needs a name, one of {sorted(schemas)}.")
        _choice(f"{part}.name", section.name, set(schemas))
        typed[part] = _merge(schemas[section.name], section, prefix=f"{part}.")
    missing = sorted(OmegaConf.missing_keys(typed))
    if missing:
        raise ConfigError(f"no value for {missing}; set it in the YAML tree or on the command line.")
    _check_parts(typed)
    _check_values(typed)
    return typed


def _check_parts(typed: DictConfig) -> None:
    # A world model brings its rollouts; adaptation needs a world model to adapt.
    has_model = typed.model is not None
    if has_model != (typed.rollout is not None):
        raise ConfigError(
            "a world model (model=...) and its rollouts (rollout=...) come together: "
            f"model={typed.model and typed.model.name}, rollout="
            f"{'set' if typed.rollout is not None else None}."
        )
    if typed.gate is not None and not has_model:
        raise ConfigError(
            f"gate={typed.gate.name} gates model rollouts; algorithm={typed.algorithm.name} has "
            "no world model."
        )
    if typed.adaptation is not None and not has_model:
        raise ConfigError(
            f"adaptation={typed.adaptation.name} needs a world model; algorithm="
            f"{typed.algorithm.name} has none."
        )


def _check_values(typed: DictConfig) -> None:
    _choice("task.name", typed.task.name, set(TASKS))
    _choice("device", typed.device, {"cpu", "cuda", "auto"})
    if typed.resume not in (True, False, "auto"):
        raise ConfigError(f"resume={typed.resume!r} is not allowed; choose true, false or auto.")
    if typed.threads is not None:
        _at_least("threads", typed.threads, 1)
    if typed.variant is not None and not re.fullmatch(r"[\w.=-]+", typed.variant):
        raise ConfigError(
            f"variant={typed.variant!r} must be a short name of letters, digits and _.=- "
            "(it becomes part of the run's label in tables and figure legends)."
        )
    _choice("logger.backend", typed.logger.backend, {"csv", "wandb"})
    _choice("logger.mode", typed.logger.mode, {"online", "offline"})
    at_least_one = [
        "total_frames",
        "frames_per_batch",
        "num_collectors",
        "eval_every",
        "eval_episodes",
        "max_consecutive_nonfinite",
        "task.epoch_length",
        "task.model_train_freq",
        "task.utd_ratio",
        "task.model_free_utd_ratio",
        "policy.batch_size",
    ]
    at_least_zero = [
        "checkpoint_every_epochs",
        "max_nonfinite_env_steps",
        "task.init_random_frames",
    ]
    positive = ["policy.lr", "policy.tau"]
    widths = ["policy.num_cells"]
    if typed.task.max_episode_steps is not None:
        at_least_one.append("task.max_episode_steps")
    if typed.policy.name == "sac":
        at_least_zero.append("policy.alpha_init")
    else:
        at_least_zero.append("policy.noise_sigma")
    model = typed.model
    if model is not None:
        at_least_one += ["model.batch_size", "model.max_epochs", "model.patience"]
        at_least_one += ["rollout.batch_size", "rollout.retain_epochs"]
        at_least_zero += ["model.min_improvement", "model.bound_coeff"]
        positive.append("model.lr")
        _at_least("model.max_holdout", model.max_holdout, 2)  # one batch to fit, one to score
        if not 0.0 < model.holdout_ratio < 1.0:
            raise ConfigError(f"model.holdout_ratio={model.holdout_ratio} must be in (0, 1).")
        if not 0.0 <= typed.rollout.real_ratio <= 1.0:
            raise ConfigError(f"rollout.real_ratio={typed.rollout.real_ratio} must be in [0, 1].")
        schedule = list(typed.task.rollout_schedule)
        if len(schedule) != 4 or schedule[2] < 1 or schedule[3] < 1 or schedule[1] < schedule[0]:
            raise ConfigError(
                f"task.rollout_schedule={schedule} must be [epoch_a, epoch_b, k_a, k_b] with "
                "epoch_a <= epoch_b and k_a, k_b >= 1."
            )
    gate = typed.gate
    if gate is not None:
        cvae = model.name == "cvae"
        if gate.signal is None:  # resolved here, so that the run's config.yaml names it
            gate.signal = CVAE_GATE_SIGNAL if cvae else ENSEMBLE_GATE_SIGNAL
        _choice("gate.signal", gate.signal, set(CVAE_SIGNALS if cvae else ENSEMBLE_SIGNALS))
        _at_least("gate.draws", gate.draws, 2)
    if gate is not None and gate.name == "macura":
        positive.append("gate.xi")
        at_least_one.append("gate.history")
        if not 0.0 < gate.zeta <= 100.0:
            raise ConfigError(f"gate.zeta={gate.zeta} must be in (0, 100].")
    if model is not None and model.name == "cvae":
        _choice("model.early_stopping_metric", model.early_stopping_metric, {"mse", "loss"})
        at_least_one.append("model.num_samples")
        at_least_zero += ["model.weight_decay", "model.kl_coeff"]
        widths += ["model.encoder_cells", "model.prior_cells", "model.decoder_cells"]
        if model.latent_dim is not None:
            _at_least("model.latent_dim", model.latent_dim, 1)
    if model is not None and model.name == "ensemble":
        _choice("model.rollout_mode", model.rollout_mode, {"sampled", "all"})
        at_least_one.append("model.num_members")
        widths.append("model.num_cells")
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
    adaptation = typed.adaptation
    if adaptation is not None:
        _choice("adaptation.feature", adaptation.feature, {"mean", "sample"})
        _choice("adaptation.update", adaptation["update"], {"prior", "prior_and_encoder"})
        at_least_one.append("adaptation.batch_size")
        at_least_zero += ["adaptation.steps", "adaptation.coeff"]
        positive.append("adaptation.lr")
        if not adaptation.bandwidths or min(adaptation.bandwidths) <= 0:
            raise ConfigError(
                f"adaptation.bandwidths={list(adaptation.bandwidths)} must be a non-empty list of "
                "positive numbers."
            )
    for key in at_least_one:
        _at_least(key, OmegaConf.select(typed, key), 1)
    for key in at_least_zero:
        _at_least(key, OmegaConf.select(typed, key), 0)
    for key in positive:
        if not OmegaConf.select(typed, key) > 0:
            raise ConfigError(f"{key}={OmegaConf.select(typed, key)} must be > 0.")
    for key in widths:
        values = list(OmegaConf.select(typed, key))
        if any(width < 1 for width in values):
            raise ConfigError(f"{key}={values}: every layer width must be >= 1.")
    if not 0.0 < typed.policy.gamma <= 1.0:
        raise ConfigError(f"policy.gamma={typed.policy.gamma} must be in (0, 1].")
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
    fpb = typed.frames_per_batch
    _multiple("eval_every", typed.eval_every, "frames_per_batch", fpb)
    _multiple("task.model_train_freq", typed.task.model_train_freq, "frames_per_batch", fpb)
    _multiple("task.epoch_length", typed.task.epoch_length, "frames_per_batch", fpb)
    _multiple("task.init_random_frames", typed.task.init_random_frames, "frames_per_batch", fpb)
    _multiple("total_frames", typed.total_frames, "frames_per_batch", fpb)
    for steps in typed.keep_checkpoints_at:
        _at_least("keep_checkpoints_at[]", steps, fpb)
        _multiple("keep_checkpoints_at[]", steps, "frames_per_batch", fpb)
    _multiple("frames_per_batch", fpb, "num_collectors", typed.num_collectors)
