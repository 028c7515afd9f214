"""Task registry, task configs and presets, and the 150-step time limit."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from torchrl.envs import GymEnv

import torchrl_cvae  # noqa: F401  (registers Reacher3D)
from torchrl_cvae.envs.tasks import (
    PAPER_MAX_EPISODE_STEPS,
    REACHER3D_ID,
    TASKS,
    get_task,
    register_envs,
)
from torchrl_cvae.envs.termination import get_termination_fn

CONFIG_DIR = Path(__file__).resolve().parents[2] / "torchrl_cvae" / "pipeline" / "conf"
# Loop values only: the task's facts (env id, sizes, episode length, termination) live in TASKS.
TASK_KEYS = {
    "name",
    "max_episode_steps",
    "target_entropy",
    "utd_ratio",
    "model_free_utd_ratio",
    "init_random_frames",
    "epoch_length",
    "model_train_freq",
    "rollout_schedule",
}


def _compose(*overrides: str) -> dict:
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(overrides=list(overrides))
    return OmegaConf.to_container(cfg, resolve=True)


@pytest.mark.parametrize("name", sorted(TASKS))
def test_task_spec_matches_gymnasium(name):
    spec = get_task(name)
    assert spec.name == name
    assert gym.spec(spec.env_id).max_episode_steps == spec.default_max_episode_steps
    env = gym.make(spec.env_id)
    assert env.observation_space.shape == (spec.observation_dim,)
    assert env.action_space.shape == (spec.action_dim,)
    env.close()
    get_termination_fn(spec.termination)  # a known name


def test_six_paper_tasks():
    assert sorted(TASKS) == sorted(
        ["inverted_pendulum", "reacher", "reacher3d", "pusher", "swimmer", "hopper"]
    )
    assert {name for name, t in TASKS.items() if t.termination != "none"} == {
        "inverted_pendulum",
        "hopper",
    }


def test_get_task_unknown():
    with pytest.raises(ValueError, match=r"hopper.*inverted_pendulum.*pusher.*reacher"):
        get_task("walker2d")


def test_register_envs_is_idempotent():
    register_envs()
    count = len(gym.registry)
    register_envs()
    assert len(gym.registry) == count
    assert gym.spec(REACHER3D_ID).max_episode_steps == 150


def test_one_config_per_task():
    files = {p.stem for p in (CONFIG_DIR / "task").glob("*.yaml")}
    assert files == set(TASKS)


@pytest.mark.parametrize("name", sorted(TASKS))
def test_task_config(name):
    spec = get_task(name)
    task = _compose(f"+task={name}")["task"]
    assert set(task) == TASK_KEYS
    assert task["name"] == name == spec.name
    assert task["max_episode_steps"] is None  # Gymnasium's registered length, unless a preset
    assert task["target_entropy"] < 0
    assert task["model_free_utd_ratio"] >= 1
    assert task["utd_ratio"] >= 1 and task["init_random_frames"] >= 1
    assert task["epoch_length"] >= 1 and task["model_train_freq"] >= 1
    epoch_start, epoch_end, length_start, length_end = task["rollout_schedule"]
    assert epoch_start <= epoch_end and 1 <= length_start <= length_end


@pytest.mark.parametrize(
    "name, expected",
    [
        # MBPO's published configs (jannerm/mbpo examples/config/<env>/0.py).
        ("inverted_pendulum", dict(target_entropy=-0.05, utd_ratio=10, init_random_frames=500,
                                   epoch_length=250, model_train_freq=250,
                                   rollout_schedule=[1, 15, 1, 1])),
        ("hopper", dict(target_entropy=-1.0, utd_ratio=20, init_random_frames=5000,
                        epoch_length=1000, model_train_freq=250,
                        rollout_schedule=[20, 150, 1, 15])),
    ],
)  # fmt: skip
def test_mbpo_published_values(name, expected):
    task = _compose(f"+task={name}")["task"]
    assert {key: task[key] for key in expected} == expected


@pytest.mark.parametrize("name", sorted(TASKS))
def test_presets(name):
    assert _compose(f"+task={name}", "+preset=paper")["task"]["max_episode_steps"] == 150
    standard = _compose(f"+task={name}", "+preset=standard")["task"]
    assert standard["max_episode_steps"] is None  # GymEnv then uses the registered length
    assert PAPER_MAX_EPISODE_STEPS == 150


def _inverted_pendulum_pd(obs: torch.Tensor) -> torch.Tensor:
    # A PD balance controller: keeps the pole up for far longer than 150 steps.
    gains = torch.tensor([1.0, 10.0, 1.0, 1.0], dtype=obs.dtype)
    return (obs * gains).sum(-1, keepdim=True).clamp(-3, 3)


@pytest.mark.parametrize("name", sorted(TASKS))
def test_paper_horizon_truncates_not_terminates(name):
    """``GymEnv(..., max_episode_steps=150)`` ends episodes by truncation at step 150."""
    spec = get_task(name)
    task = _compose(f"+task={name}", "+preset=paper")["task"]
    kwargs = {}
    if name == "hopper":
        # A zero-action hopper falls after ~140 steps; keep it alive to reach the limit.
        kwargs["terminate_when_unhealthy"] = False
    env = GymEnv(spec.env_id, max_episode_steps=task["max_episode_steps"], **kwargs)
    env.set_seed(0)

    def policy(td):
        obs = td["observation"]
        if name == "inverted_pendulum":
            action = _inverted_pendulum_pd(obs)
        else:
            action = torch.zeros(spec.action_dim)
        return td.set("action", action.to(env.action_spec.dtype))

    rollout = env.rollout(160, policy, break_when_any_done=False)
    truncated = rollout["next", "truncated"].squeeze(-1)
    assert truncated.nonzero().squeeze(-1).tolist() == [149]
    assert not rollout["next", "terminated"].any()
    assert rollout["next", "done"].squeeze(-1).tolist() == truncated.tolist()
    env.close()


def test_task_returns_benchmark_runs(tmp_path):
    script = Path(__file__).resolve().parents[2] / "benchmarks" / "task_returns.py"
    output = tmp_path / "returns.json"
    args = ["--episodes", "2", "--tasks", "inverted_pendulum", "reacher3d", "--output", str(output)]
    subprocess.run(
        [sys.executable, str(script), *args], check=True, capture_output=True, timeout=120
    )
    record = json.loads(output.read_text())
    assert record["settings"]["max_steps"] == 150
    ip, reacher3d = record["tasks"]["inverted_pendulum"], record["tasks"]["reacher3d"]
    assert reacher3d["zero"]["lengths"] == [150, 150]
    assert reacher3d["random"]["mean"] < reacher3d["zero"]["mean"] < 0
    assert all(n < 150 for n in ip["random"]["lengths"])  # a random pendulum falls


if __name__ == "__main__":
    pytest.main([__file__])
