"""Snapshot and restore the full state of a Gymnasium MuJoCo env inside a TorchRL ``GymEnv``.

A resumed run must continue the real env mid-episode exactly where it stopped: physics
(``mj_getState`` with ``mjSTATE_INTEGRATION``: time, qpos, qvel, actuator and warm-start state),
the episode's step count in ``TimeLimit`` and the env's random generator (next reset states).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from torchrl.envs import EnvBase, TransformedEnv

_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


def _gym_env(env: EnvBase):
    while isinstance(env, TransformedEnv):
        env = env.base_env
    gym_env = getattr(env, "_env", None)
    if gym_env is None or not hasattr(gym_env.unwrapped, "data"):
        raise TypeError(
            f"expected a TorchRL GymEnv around a Gymnasium MuJoCo env, got {type(env).__name__}."
        )
    return gym_env


def _wrappers(gym_env):
    while True:
        yield gym_env
        if not hasattr(gym_env, "env"):
            return
        gym_env = gym_env.env


def get_gym_env_state(env: EnvBase) -> dict[str, Any]:
    """The state of ``env``'s MuJoCo simulation, time limit and random generator, as plain data.

    Examples:
        >>> from torchrl.envs import GymEnv
        >>> env = GymEnv("InvertedPendulum-v5")
        >>> _ = env.reset()
        >>> state = get_gym_env_state(env)
        >>> _ = env.rand_step()
        >>> set_gym_env_state(env, state)  # back to the moment of the snapshot
    """
    gym_env = _gym_env(env)
    base = gym_env.unwrapped
    physics = np.empty(mujoco.mj_stateSize(base.model, _SPEC))
    mujoco.mj_getState(base.model, base.data, physics, _SPEC)
    wrappers = {}
    for index, wrapper in enumerate(_wrappers(gym_env)):
        for attr in ("_elapsed_steps", "_has_reset"):
            if attr in vars(wrapper):
                wrappers[f"{index}.{attr}"] = vars(wrapper)[attr]
    return dict(physics=physics, wrappers=wrappers, np_random=base.np_random.bit_generator.state)


def set_gym_env_state(env: EnvBase, state: dict[str, Any]) -> None:
    """Restore a state taken by :func:`get_gym_env_state` (same env id)."""
    gym_env = _gym_env(env)
    base = gym_env.unwrapped
    mujoco.mj_setState(base.model, base.data, np.asarray(state["physics"]), _SPEC)
    mujoco.mj_forward(base.model, base.data)
    wrappers = list(_wrappers(gym_env))
    for key, value in state["wrappers"].items():
        index, attr = key.split(".")
        setattr(wrappers[int(index)], attr, value)
    base.np_random.bit_generator.state = state["np_random"]
