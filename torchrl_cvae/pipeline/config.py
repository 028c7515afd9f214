"""Validation of the pipeline's config, applied before any work starts.

``validate(cfg)`` merges the composed Hydra config into the schema
(:mod:`torchrl_cvae.pipeline.schema`), so an unknown key, a missing value or a wrong type stops
the run with the key's full name. Each optional part is typed by its ``name`` through its
registry (:mod:`torchrl_cvae.pipeline.recipes`): an unknown name is a one-line error that lists
the registered ones. Then the values are checked (positive budgets, ratios in [0, 1], known task
and algorithm, divisibility of the cadences, parts that fit together, each part's own checks),
with messages that name the key and what is allowed.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Sequence
from importlib import resources
from typing import Any

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException

from torchrl_cvae.envs.tasks import TASKS
from torchrl_cvae.pipeline.recipes import PART_REGISTRIES, WORLD_MODELS
from torchrl_cvae.pipeline.registry import ConfigError
from torchrl_cvae.pipeline.run_dir import _flat
from torchrl_cvae.pipeline.schema import RunConfig, at_least, choice, layer_widths, positive
from torchrl_cvae.utils.precision import PRECISIONS

__all__ = ["ConfigError", "algorithm_names", "validate", "validate_lanes"]


def algorithm_names() -> list[str]:
    """The algorithms: the files of the config group ``algorithm`` shipped with the package."""
    group = resources.files("torchrl_cvae.pipeline.conf") / "algorithm"
    return sorted(p.name.removesuffix(".yaml") for p in group.iterdir() if p.name.endswith(".yaml"))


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


def validate(cfg: DictConfig, *, algorithm_choice: str | None = None) -> DictConfig:
    """Return ``cfg`` merged into the schema, or raise :class:`ConfigError` naming the bad key.

    ``algorithm_choice`` is the ``algorithm=`` option Hydra composed (the command line passes
    it): ``algorithm.name`` must name it, so that a run's label is the algorithm it ran.
    """
    hydra_free = OmegaConf.masked_copy(cfg, [k for k in cfg.keys() if k != "hydra"])
    try:
        OmegaConf.resolve(hydra_free)
    except OmegaConfBaseException as err:
        raise ConfigError(f"{err.full_key}: {err.msg}") from None
    typed = _merge(RunConfig, hydra_free)
    for registry in PART_REGISTRIES:
        section = typed.get(registry.group)
        if section is None:
            continue
        if not isinstance(section, DictConfig) or "name" not in section:
            raise ConfigError(f"{registry.group} needs a name, one of {registry.names()}.")
        part = registry[section.name]  # an unknown name lists the known ones
        typed[registry.group] = _merge(part.schema, section, prefix=f"{registry.group}.")
    missing = sorted(OmegaConf.missing_keys(typed))
    if missing:
        raise ConfigError(
            f"no value for {missing}; set it in the YAML tree or on the command line."
        )
    _check_algorithm(typed.algorithm.name, algorithm_choice)
    _check_parts(typed)
    _check_values(typed)
    for registry in PART_REGISTRIES:
        section = typed.get(registry.group)
        if section is not None and registry[section.name].check is not None:
            registry[section.name].check(typed)
    return typed


def _check_algorithm(name: str, composed: str | None) -> None:
    # The label of a run's tables and figures is the algorithm it ran, not a free name.
    choice("algorithm.name", name, set(algorithm_names()))
    if composed is not None and composed != name:
        raise ConfigError(
            f"algorithm.name={name!r} but the composed algorithm is algorithm={composed}: choose "
            "the algorithm with algorithm=<name> (it sets its parts and its name), and a label "
            "for a changed setting with variant=<label>."
        )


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
    choice("task.name", typed.task.name, set(TASKS))
    choice("device", typed.device, {"cpu", "cuda", "auto"})
    choice("precision", typed.precision, set(PRECISIONS))
    if typed.resume not in (True, False, "auto"):
        raise ConfigError(f"resume={typed.resume!r} is not allowed; choose true, false or auto.")
    if typed.threads is not None:
        at_least(typed, 1, "threads")
    if typed.variant is not None and not re.fullmatch(r"[\w.=-]+", typed.variant):
        raise ConfigError(
            f"variant={typed.variant!r} must be a short name of letters, digits and _.=- "
            "(it becomes part of the run's label in tables and figure legends)."
        )
    if typed.seeds is not None:
        _check_seeds(typed)
    choice("logger.backend", typed.logger.backend, {"csv", "wandb"})
    choice("logger.mode", typed.logger.mode, {"online", "offline"})
    at_least(
        typed,
        1,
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
    )
    at_least(typed, 0, "checkpoint_every_epochs", "max_nonfinite_env_steps")
    at_least(typed, 0, "task.init_random_frames")
    positive(typed, "policy.lr", "policy.tau")
    layer_widths(typed, "policy.num_cells")
    if typed.task.max_episode_steps is not None:
        at_least(typed, 1, "task.max_episode_steps")
    if typed.model is not None:
        _check_model_round(typed)
    if typed.gate is not None:
        _check_gate_signal(typed)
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
        if steps < fpb:
            raise ConfigError(f"keep_checkpoints_at[]={steps} must be >= {fpb}.")
        _multiple("keep_checkpoints_at[]", steps, "frames_per_batch", fpb)
    _multiple("frames_per_batch", fpb, "num_collectors", typed.num_collectors)


def _check_model_round(typed: DictConfig) -> None:
    # What every world model's training round and rollouts need, whatever the model.
    model = typed.model
    at_least(typed, 1, "model.batch_size", "model.max_epochs", "model.patience")
    at_least(typed, 1, "rollout.batch_size", "rollout.retain_epochs")
    at_least(typed, 0, "model.min_improvement", "model.bound_coeff")
    positive(typed, "model.lr")
    at_least(typed, 2, "model.max_holdout")  # one batch to fit, one to score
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


def _check_gate_signal(typed: DictConfig) -> None:
    # The gate scores branches with one of the world model's own signals.
    gate, model = typed.gate, WORLD_MODELS[typed.model.name]
    if gate.signal is None:  # resolved here, so that the run's config.yaml names it
        gate.signal = model.info["default_gate_signal"]
    choice("gate.signal", gate.signal, set(model.info["uncertainty_signals"]))
    at_least(typed, 2, "gate.draws")


# ------------------------------------------------------------------------ seeds in one process


def _check_seeds(typed: DictConfig) -> None:
    seeds = list(typed.seeds)
    if not seeds:
        raise ConfigError(
            "seeds=[] is empty: give one seed or more (seeds=[0,1,2]), or seeds=null for one run "
            "of seed."
        )
    twice = sorted({s for s in seeds if seeds.count(s) > 1})
    if twice:
        raise ConfigError(f"seeds={seeds} names {twice} more than once; each seed runs once.")
    if min(seeds) < 0:
        raise ConfigError(f"seeds={seeds}: every seed must be >= 0.")
    if typed.logger.backend == "wandb" and len(seeds) > 1:
        raise ConfigError(
            f"logger=wandb with seeds={seeds}: W&B keeps one run per process; use logger=csv, "
            "or one process per seed (-m seed=...)."
        )


def _override_keys(overrides: Sequence[str]) -> set[str]:
    # "seed=3", "+seed=3", "++seed=3" -> "seed"; "~seed" -> "seed"
    return {o.split("=", 1)[0].lstrip("+~") for o in overrides}


def validate_lanes(
    cfg: DictConfig, *, algorithm_choice: str | None = None, overrides: Sequence[str] = ()
) -> list[DictConfig]:
    """The validated config of each run the composed ``cfg`` asks for: ``[validate(cfg)]``, or
    with ``seeds=[...]`` one per seed, each the config of that seed's single run (``seed`` set
    to it, ``seeds=null``, and ``run_dir``, which interpolates ``${seed}``, resolved with it).

    ``cfg`` is the composed, unresolved config (``run_dir`` still holds ``${seed}``).
    ``overrides`` are the command line's (Hydra's task overrides): ``seed=`` beside ``seeds=``
    is a conflict. Without them (from Python), ``seeds`` wins and ``seed`` is not used.
    """
    typed = validate(cfg, algorithm_choice=algorithm_choice)
    if typed.seeds is None:
        return [typed]
    if "seed" in _override_keys(overrides):
        raise ConfigError(
            f"seed={typed.seed} and seeds={list(typed.seeds)} both given: seed names one run, "
            "seeds the runs stacked in one process; give one of them."
        )
    lanes = []
    for seed in typed.seeds:
        lane = copy.deepcopy(cfg)
        OmegaConf.set_readonly(lane, False)
        lane.seed, lane.seeds = seed, None
        lanes.append(validate(lane, algorithm_choice=algorithm_choice))
    run_dirs = [lane.run_dir for lane in lanes]
    if len(set(run_dirs)) < len(run_dirs):
        same = sorted({d for d in run_dirs if run_dirs.count(d) > 1})
        raise ConfigError(
            f"run_dir={same[0]} is the folder of more than one of seeds={list(typed.seeds)}: put "
            "${seed} in run_dir (the default is runs/${task.name}/${algorithm.name}/seed${seed})."
        )
    return lanes


def check_lanes_agree(cfgs: Sequence[DictConfig]) -> None:
    """The lanes of one process advance in lockstep: their configs may differ in ``seed`` and
    ``run_dir`` only (what :func:`validate_lanes` gives)."""
    flat = [_flat(OmegaConf.to_container(c, resolve=True)) for c in cfgs]
    for other in flat[1:]:
        changed = sorted(
            k
            for k in set(flat[0]) | set(other)
            if k not in ("seed", "run_dir") and flat[0].get(k) != other.get(k)
        )
        if changed:
            raise ConfigError(
                f"the runs stacked in one process differ in {changed}: they may differ in seed "
                "and run_dir only (validate_lanes gives such configs)."
            )

