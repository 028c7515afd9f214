"""Every algorithm runs through the one loop: CSV, exact resume, and no per-algorithm code in it."""

import ast
import inspect
import os

import pandas as pd
import pytest
import torch
from tests._helpers import compose_run_config

from torchrl_cvae.pipeline import train as cvae_mbpo
from torchrl_cvae.pipeline.config import ConfigError, algorithm_names, validate
from torchrl_cvae.pipeline.recipes import MODEL_TRAINERS, PART_REGISTRIES, make_recipe
from torchrl_cvae.pipeline.factories import BASE_COLUMNS, TIME_COLUMNS, make_env

from torchrl_cvae.trainers.protocols import Adapter, ModelTrainer, PolicyUpdater

ALGORITHMS = algorithm_names()
# 4 epochs of 50 env steps (the first 2 random), rows and checkpoints every 50, a model round
# every 100: the second half starts from a checkpoint between two model rounds.
SHORT = ("preset=smoke", "task.epoch_length=50", "eval_every=50", "total_frames=200")


def cfg_of(algorithm, run_dir, *overrides):
    return validate(
        compose_run_config(*SHORT, f"algorithm={algorithm}", f"run_dir={run_dir}", *overrides)
    )


def csv_without_times(run_dir):
    return pd.read_csv(os.path.join(run_dir, "metrics.csv")).drop(columns=list(TIME_COLUMNS))


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_each_algorithm_runs_and_resumes_exactly(tmp_path, algorithm):
    cvae_mbpo.train(cfg_of(algorithm, tmp_path / "full"))  # 4 epochs
    cvae_mbpo.train(cfg_of(algorithm, tmp_path / "split", "total_frames=100"))  # 2 epochs
    cvae_mbpo.train(cfg_of(algorithm, tmp_path / "split", "resume=true"))  # 2 more
    full, split = csv_without_times(tmp_path / "full"), csv_without_times(tmp_path / "split")
    pd.testing.assert_frame_equal(full, split)

    assert list(full.columns[: len(BASE_COLUMNS)]) == list(BASE_COLUMNS)
    assert full["env_steps"].tolist() == [50, 100, 150, 200]
    assert full["eval/return_mean"].notna().all()
    assert full["policy/loss_actor"].iloc[1:].notna().all()  # learning starts at step 100
    model_based = algorithm not in ("sac", "ddpg")
    assert ("model/rounds" in full.columns) == model_based
    if model_based:
        assert full["model/rounds"].tolist() == [0, 1, 1, 2]
        assert (
            full["model/holdout_one_step_mse"].iloc[-1]
            < full["model/holdout_zero_change_mse"].iloc[-1]
        )
    adapts = algorithm in ("cvae_mbpo", "ampo")
    assert ("model/mmd_last" in full.columns) == adapts
    if adapts:
        assert full["model/mmd_last"].iloc[[1, 3]].notna().all()
    # G = 1 in the smoke preset for every algorithm: one update per env step from step 100
    assert full["policy/updates"].iloc[-1] == 110


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_each_recipe_keeps_the_contracts(tmp_path, algorithm):
    cfg = cfg_of(algorithm, tmp_path / "run")
    env = make_env(cfg, 0, torch.device("cpu"))
    recipe = make_recipe(cfg, env, torch.device("cpu"))
    assert isinstance(recipe.updater, PolicyUpdater)
    assert recipe.has_world_model == (algorithm not in ("sac", "ddpg"))
    if recipe.has_world_model:
        assert isinstance(recipe.model_trainer, ModelTrainer)
        assert recipe.utd_ratio == cfg.task.utd_ratio and recipe.real_ratio == 0.05
    else:
        assert recipe.utd_ratio == cfg.task.model_free_utd_ratio and recipe.real_ratio == 1.0
    assert (recipe.adapter is not None) == (algorithm in ("cvae_mbpo", "ampo"))
    if recipe.adapter is not None:
        assert isinstance(recipe.adapter, Adapter)
    # DDPG explores with noise around its deterministic actor; SAC samples its own policy
    assert (recipe.exploration_policy is recipe.policy) == (algorithm != "ddpg")
    env.close()


def test_the_loop_has_no_per_algorithm_code():
    """The loop itself (``run_loop``) names no algorithm or part, reads no part's ``name``, and
    asks no ``isinstance``: it branches only on named cadence checks and on what the recipe has."""
    tree = ast.parse(inspect.getsource(cvae_mbpo.run_loop))
    registered = {part.name for reg in (*PART_REGISTRIES, MODEL_TRAINERS) for part in reg}
    names = {*ALGORITHMS, *registered}
    literals = {
        node.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and isinstance(node.value, str)
    }
    assert not literals & names, literals & names
    attributes = {node.attr for node in ast.walk(tree) if isinstance(node, ast.Attribute)}
    assert "name" not in attributes - {"__name__"} or _only_labels(tree)
    calls = {
        n.func.id
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
    }
    assert "isinstance" not in calls and "type" not in calls
    branches = [ast.unparse(n.test) for n in ast.walk(tree) if isinstance(n, (ast.If, ast.While))]
    model_branches = [b for b in branches if "recipe." in b]
    assert model_branches == [
        "recipe.has_world_model and cadence.should_train_model(env_steps)",
        "recipe.adapter is not None and cadence.should_adapt(epoch) and len(lane.model_rb)",
    ], model_branches
    assert not [b for b in branches if "cfg.model" in b or "cfg.policy" in b or "algorithm" in b]


def _only_labels(tree: ast.AST) -> bool:
    # ``cfg.algorithm.name`` and ``cfg.task.name`` may label the progress bar, nothing else.
    uses = [
        ast.unparse(n) for n in ast.walk(tree) if isinstance(n, ast.Attribute) and n.attr == "name"
    ]
    return set(uses) <= {"cfg.algorithm.name", "cfg.task.name"}


@pytest.mark.slow
@pytest.mark.parametrize(
    "algorithm, gate",
    [("cvae_mbpo", "gate=macura"), ("mbpo", "gate=m2ac"), ("cvae_no_adapt", "gate=m2ac")],
)
def test_gated_rollouts_log_what_they_keep_and_resume_exactly(tmp_path, algorithm, gate):
    # Rollouts of up to k = 3 steps; MACURA's threshold history is checkpointed with the run.
    gated = (gate, "task.rollout_schedule=[1,15,3,3]")
    cvae_mbpo.train(cfg_of(algorithm, tmp_path / "full", *gated))
    cvae_mbpo.train(cfg_of(algorithm, tmp_path / "split", *gated, "total_frames=100"))
    cvae_mbpo.train(cfg_of(algorithm, tmp_path / "split", *gated, "resume=true"))
    full, split = csv_without_times(tmp_path / "full"), csv_without_times(tmp_path / "split")
    pd.testing.assert_frame_equal(full, split)
    rounds = full[full["model/rounds"] > full["model/rounds"].shift(fill_value=0)]
    kept = rounds[["model/rollout_kept_step1", "model/rollout_kept_step2"]]
    assert (kept.to_numpy() <= 1.0).all() and (kept.diff(axis=1).iloc[:, 1] <= 0).all()
    share = rounds["model/rollout_kept_share"]
    assert ((share > 0) & (share < 1)).all()  # the gate kept some transitions, not all
    # masked transitions never reach the model buffer: after the first round it holds exactly
    # what was kept from the smoke preset's 200 start states
    first = rounds.iloc[0]
    assert first["model/buffer_size"] == round(first["model/rollout_mean_length"] * 200)
    if gate == "gate=macura":
        assert rounds["model/rollout_threshold"].notna().all()


@pytest.mark.slow
def test_a_gate_that_keeps_nothing_leaves_sac_on_real_data_and_skips_adaptation(tmp_path):
    # ξ far below 1: κ is under every step-1 uncertainty, so no branch is kept. The model buffer
    # stays empty, the SAC batches are all real (sample_mixed), and MMD adaptation has no
    # simulated data to pull, so it does not run; the run finishes.
    cvae_mbpo.train(
        cfg_of(
            "cvae_mbpo", tmp_path, "gate=macura", "gate.xi=1e-6", "task.rollout_schedule=[1,15,3,3]"
        )
    )
    rounds = csv_without_times(tmp_path).dropna(subset=["model/rollout_kept_share"])
    assert len(rounds) and (rounds["model/rollout_kept_share"] == 0).all()
    assert (rounds["model/buffer_size"] == 0).all() and rounds["model/mmd_last"].isna().all()
    assert (rounds["policy/updates"] > 0).all()


def test_gate_config_errors():
    with pytest.raises(ConfigError, match="gate=macura gates model rollouts; algorithm=sac"):
        cfg_of("sac", "run", "gate=macura")
    with pytest.raises(ConfigError, match=r"gate.signal='gjs' is not allowed"):
        cfg_of("cvae_mbpo", "run", "gate=m2ac", "gate.signal=gjs")  # an ensemble's signal
    with pytest.raises(ConfigError, match=r"gate.zeta=0.0 must be in \(0, 100\]"):
        cfg_of("mbpo", "run", "gate=macura", "gate.zeta=0")
