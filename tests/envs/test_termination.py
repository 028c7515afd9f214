"""Termination functions agree with the real Gymnasium envs' ``terminated`` flag."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import torchrl_cvae  # noqa: F401  (registers Reacher3D)
from torchrl_cvae.envs.tasks import TASKS
from torchrl_cvae.envs.termination import (
    TERMINATION_FNS,
    get_termination_fn,
    hopper_termination,
    inverted_pendulum_termination,
    no_termination,
)


def _random_transitions(env_id: str, num_steps: int, seed: int):
    """Random-policy transitions (s, a, s', terminated) of ``env_id``, resetting when done."""
    env = gym.make(env_id)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    observations, actions, next_observations, terminated = [], [], [], []
    for _ in range(num_steps):
        action = env.action_space.sample()
        next_obs, _, term, trunc, _ = env.step(action)
        observations.append(obs)
        actions.append(action)
        next_observations.append(next_obs)
        terminated.append(term)
        obs = env.reset()[0] if term or trunc else next_obs
    env.close()
    return (
        torch.as_tensor(np.stack(observations)),
        torch.as_tensor(np.stack(actions)),
        torch.as_tensor(np.stack(next_observations)),
        torch.as_tensor(terminated).unsqueeze(-1),
    )


@pytest.mark.parametrize(
    "env_id, fn, num_steps",
    [
        ("InvertedPendulum-v5", inverted_pendulum_termination, 3000),
        ("Hopper-v5", hopper_termination, 4000),
    ],
)
def test_agrees_with_env_on_every_step(env_id, fn, num_steps):
    obs, action, next_obs, terminated = _random_transitions(env_id, num_steps, seed=0)
    # A random policy falls over quickly, so both outcomes occur many times.
    assert 50 < terminated.sum() < num_steps - 50
    predicted = fn(obs, action, next_obs)
    assert predicted.dtype == torch.bool and predicted.shape == (num_steps, 1)
    mismatch = (predicted != terminated).squeeze(-1).nonzero().squeeze(-1)
    assert mismatch.numel() == 0, f"disagrees with {env_id} at steps {mismatch[:10].tolist()}"


@pytest.mark.parametrize("task", [name for name, t in TASKS.items() if t.termination == "none"])
def test_never_terminating_tasks(task):
    env_id = TASKS[task].env_id
    obs, action, next_obs, terminated = _random_transitions(env_id, 300, seed=1)
    assert not terminated.any()


@pytest.mark.parametrize("fn", list(TERMINATION_FNS.values()))
@pytest.mark.parametrize("batch", [(), (5,), (2, 3)])
def test_shape_and_dtype(fn, batch):
    obs = torch.zeros(*batch, 11)
    obs[..., 0] = 1.25  # a healthy hopper height
    done = fn(obs, torch.zeros(*batch, 3), obs)
    assert done.shape == (*batch, 1)
    assert done.dtype == torch.bool
    assert not done.any()


def test_non_finite_terminates():
    obs = torch.zeros(3, 11)
    obs[:, 0] = 1.25
    obs[0, 5] = float("nan")
    obs[1, 7] = float("inf")
    for fn in (hopper_termination, inverted_pendulum_termination):
        assert fn(obs, None, obs).squeeze(-1).tolist()[:2] == [True, True]


def test_hopper_thresholds():
    obs = torch.zeros(6, 11)
    obs[:, 0] = 1.25
    obs[1, 0] = 0.7  # height must be strictly above 0.7
    obs[2, 1] = 0.2  # |angle| must be strictly below 0.2
    obs[3, 1] = -0.2
    obs[4, 3] = 100.0  # a joint angle out of (-100, 100)
    obs[5, 0] = 0.7001
    expected = [False, True, True, True, True, False]
    assert hopper_termination(None, None, obs).squeeze(-1).tolist() == expected


def test_inverted_pendulum_threshold():
    obs = torch.zeros(3, 4)
    obs[:, 1] = torch.tensor([0.2, 0.2001, -0.2001])  # Gymnasium: |angle| > 0.2
    assert inverted_pendulum_termination(None, None, obs).squeeze(-1).tolist() == [
        False,
        True,
        True,
    ]


def test_hopper_clipped_velocity_corner_case():
    """Documented limitation: a raw |qvel| >= 100 is unhealthy, but the observation clips it to 10.

    Random policies never get there (0 disagreements in 150k steps when this was written),
    so the rule is unobservable rather than wrong; this test pins the behaviour down.
    """
    env = gym.make("Hopper-v5").unwrapped
    env.reset(seed=0)
    qvel = env.init_qvel.copy()
    qvel[3] = 150.0  # a joint velocity, not the torso's
    env.set_state(env.init_qpos, qvel)
    assert not env.is_healthy
    obs = torch.as_tensor(env._get_obs())
    assert obs[8] == 10.0
    assert not hopper_termination(obs, None, obs).item()


def test_get_termination_fn():
    assert get_termination_fn("inverted_pendulum") is inverted_pendulum_termination
    assert get_termination_fn("hopper") is hopper_termination
    assert get_termination_fn("none") is no_termination
    assert get_termination_fn(None) is no_termination
    with pytest.raises(ValueError, match=r"hopper.*inverted_pendulum.*none"):
        get_termination_fn("walker")


if __name__ == "__main__":
    pytest.main([__file__])
