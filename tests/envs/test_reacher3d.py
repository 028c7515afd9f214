"""Reacher3D: model facts, forward kinematics vs MuJoCo, reward, resets, TorchRL, rendering."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import textwrap

import gymnasium as gym
import mujoco
import numpy as np
import pytest
import torch
from torchrl.envs import GymEnv, check_env_specs

import torchrl_cvae  # noqa: F401  (registers Reacher3D)
from torchrl_cvae.envs.reacher3d import Reacher3DEnv, reacher3d_fingertip, reacher3d_reward
from torchrl_cvae.envs.tasks import REACHER3D_ID

DEFAULT_GOAL = np.array([0.0, 0.25, 0.0])


@pytest.fixture
def env():
    env = gym.make(REACHER3D_ID)
    yield env
    env.close()


def _site(env, name):
    return env.unwrapped.data.site_xpos[env.unwrapped.model.site(name).id].copy()


def test_model_facts(env):
    model = env.unwrapped.model
    assert env.unwrapped.dt == pytest.approx(0.02)
    assert np.all(model.opt.gravity == 0)
    assert model.nu == 7 and model.nq == 10 and model.nv == 10
    np.testing.assert_array_equal(model.actuator_ctrlrange, np.tile([-20.0, 20.0], (7, 1)))
    np.testing.assert_array_equal(env.action_space.low, -20)
    np.testing.assert_array_equal(env.action_space.high, 20)
    assert env.observation_space.shape == (17,)
    assert env.spec.max_episode_steps == 150
    assert isinstance(env.unwrapped, Reacher3DEnv)


def test_observation_layout(env):
    env.reset(seed=0)
    obs = None
    for _ in range(5):
        obs, *_ = env.step(env.action_space.sample())
    data = env.unwrapped.data
    np.testing.assert_array_equal(obs[:10], data.qpos)
    np.testing.assert_array_equal(obs[10:], data.qvel[:7])
    np.testing.assert_allclose(obs[7:10], _site(env, "goal"), atol=1e-12)
    assert np.abs(obs[10:]).max() > 0  # the arm moved


def test_fingertip_matches_mujoco_site(env):
    """Analytic forward kinematics == MuJoCo's fingertip site, over random joint states."""
    rng = np.random.default_rng(0)
    model, data = env.unwrapped.model, env.unwrapped.data
    qpos = rng.uniform(-np.pi, np.pi, size=(500, 10))
    sites = np.empty((500, 3))
    for i, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        sites[i] = _site(env, "fingertip")
        np.testing.assert_allclose(q[7:10], _site(env, "goal"), atol=1e-12)
    # Batched numpy (float64), batched torch (float32), and a [2, 250] batch.
    np.testing.assert_allclose(reacher3d_fingertip(qpos), sites, atol=1e-12)
    ee32 = reacher3d_fingertip(torch.as_tensor(qpos, dtype=torch.float32))
    assert ee32.dtype == torch.float32
    np.testing.assert_allclose(ee32.numpy(), sites, atol=1e-5)
    ee = reacher3d_fingertip(torch.as_tensor(qpos).reshape(2, 250, 10))
    np.testing.assert_allclose(ee.reshape(500, 3).numpy(), sites, atol=1e-12)


def test_fingertip_zero_pose():
    # Arm stretched along +x from the shoulder at y = -0.188: reach 0.1 + 0.4 + 0.321 + 0.16828.
    np.testing.assert_allclose(reacher3d_fingertip(np.zeros(7)), [0.98928, -0.188, 0.0])


def test_reward_from_observation_matches_env(env):
    """The env's reward equals the observation-only formula and MuJoCo's own site distance."""
    env.reset(seed=3)
    env.action_space.seed(3)
    observations, actions, rewards = [], [], []
    for _ in range(100):
        action = env.action_space.sample()
        obs, reward, terminated, truncated, info = env.step(action)
        site_reward = -np.sum((_site(env, "fingertip") - _site(env, "goal")) ** 2)
        expected = site_reward - 0.01 * np.sum(np.square(action.astype(np.float64)))
        assert reward == pytest.approx(expected, abs=1e-9)
        assert info["reward_dist"] == pytest.approx(site_reward, abs=1e-12)
        assert not terminated and not truncated
        observations.append(obs)
        actions.append(action)
        rewards.append(reward)
    obs, act = np.stack(observations), np.stack(actions).astype(np.float64)
    np.testing.assert_allclose(reacher3d_reward(obs, act)[:, 0], rewards, atol=1e-9)
    batched = reacher3d_reward(
        torch.as_tensor(obs).view(4, 25, 17), torch.as_tensor(act).view(4, 25, 7)
    )
    assert batched.shape == (4, 25, 1)
    np.testing.assert_allclose(batched.reshape(-1).numpy(), rewards, atol=1e-9)


def test_reward_unbatched_and_values():
    obs = torch.zeros(17)
    obs[7:10] = torch.tensor([0.98928, -0.188, 1.0])  # 1 m above the zero-pose fingertip
    action = torch.full((7,), 10.0)
    # -1 (squared distance) - 0.01 * 7 * 100 (control cost)
    assert reacher3d_reward(obs, action).shape == (1,)
    assert reacher3d_reward(obs, action).item() == pytest.approx(-8.0)


def test_reset_goal_distribution(env):
    arms, goals = [], []
    obs, _ = env.reset(seed=0)
    for _ in range(400):
        arms.append(obs[[*range(7), *range(10, 17)]])
        goals.append(obs[7:10])
        obs, _ = env.reset()
    goals = np.stack(goals)
    np.testing.assert_array_equal(np.stack(arms), 0)  # the arm starts at rest in its zero pose
    # Mean within ~4 standard errors of the default goal, std 0.1 per axis.
    np.testing.assert_allclose(goals.mean(0), DEFAULT_GOAL, atol=0.02)
    np.testing.assert_allclose(goals.std(0), 0.1, atol=0.015)
    assert len(np.unique(goals[:, 0])) == 400


def test_seeded_resets_are_reproducible():
    def trajectory(seed):
        env = gym.make(REACHER3D_ID)
        obs = [env.reset(seed=seed)[0]]
        env.action_space.seed(seed)
        for _ in range(20):
            obs.append(env.step(env.action_space.sample())[0])
        obs.append(env.reset()[0])  # the unseeded reset after a seeded one is reproducible too
        return np.stack(obs)

    np.testing.assert_array_equal(trajectory(7), trajectory(7))
    assert not np.allclose(trajectory(7)[0], trajectory(8)[0])


def test_truncates_at_150_and_never_terminates(env):
    env.reset(seed=0)
    for t in range(150):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated
        assert truncated == (t == 149)


def test_pickle_roundtrip(env):
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    assert isinstance(clone, Reacher3DEnv)
    assert clone.reset(seed=1)[0].shape == (17,)


def test_torchrl_gym_env():
    env = GymEnv(REACHER3D_ID)
    check_env_specs(env, seed=0)
    rollout = env.rollout(160, break_when_any_done=False)
    assert rollout["next", "truncated"].squeeze(-1).nonzero().squeeze(-1).tolist() == [149]
    assert not rollout["next", "terminated"].any()
    env.close()


_RENDER_SCRIPT = textwrap.dedent(
    """
    import gymnasium as gym, numpy as np, torchrl_cvae
    env = gym.make("torchrl_cvae/Reacher3D-v0", render_mode="rgb_array", width=96, height=64)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (64, 96, 3) and frame.dtype == np.uint8, frame.shape
    assert frame.std() > 1.0, "blank frame"
    print("RENDER_OK")
    """
)


def test_render_headless():
    """Renders offscreen with EGL or OSMesa; skipped where neither backend works."""
    backends = [os.environ["MUJOCO_GL"]] if os.environ.get("MUJOCO_GL") else ["egl", "osmesa"]
    errors = []
    for backend in backends:
        result = subprocess.run(
            [sys.executable, "-c", _RENDER_SCRIPT],
            env={**os.environ, "MUJOCO_GL": backend},
            capture_output=True,
            text=True,
            timeout=120,
        )
        if "RENDER_OK" in result.stdout:
            return
        if "AssertionError" in result.stderr:
            pytest.fail(f"rendering with {backend} ran but gave a bad frame:\n{result.stderr}")
        errors.append(f"{backend}: {result.stderr.strip().splitlines()[-1:]}")
    pytest.skip(f"no headless MuJoCo rendering backend available ({'; '.join(errors)})")


if __name__ == "__main__":
    pytest.main([__file__])
