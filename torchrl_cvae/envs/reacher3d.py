"""Reacher3D: a 7-DoF arm reaching a goal in 3D, after PETS's reacher (Chua et al., 2018).

Gymnasium has no 3D reacher, so this module provides one: an MJCF model
(``assets/reacher3d.xml``), the :class:`Reacher3DEnv` Gymnasium environment and a pure
reward function, :func:`reacher3d_reward`, that needs nothing but the observation and the
action. Model-based rollouts can therefore score imagined transitions with the same formula
the real environment uses.

The environment is registered as ``torchrl_cvae/Reacher3D-v0`` when :mod:`torchrl_cvae` is
imported (see :func:`torchrl_cvae.envs.tasks.register_envs`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar, TypeVar

import mujoco
import numpy as np
import torch
from gymnasium import utils
from gymnasium.envs.mujoco import MujocoEnv
from gymnasium.spaces import Box

__all__ = [
    "REACHER3D_ASSET",
    "Reacher3DEnv",
    "reacher3d_fingertip",
    "reacher3d_reward",
]

REACHER3D_ASSET = str(Path(__file__).parent / "assets" / "reacher3d.xml")

# Geometry of assets/reacher3d.xml; keep the two in sync (tests compare them).
_SHOULDER = (0.0, -0.188, 0.0)
_SHOULDER_OFFSET = 0.1
_UPPER_ARM = 0.4
_FOREARM = 0.321
_WRIST_TO_TIP = 0.16828

_DEFAULT_CAMERA_CONFIG = {
    "distance": 2.4,
    "elevation": -30.0,
    "azimuth": 135.0,
    "lookat": np.array([0.1, 0.0, -0.1]),
}

ArrayT = TypeVar("ArrayT", torch.Tensor, np.ndarray)


def _rot_x(c, s, v):
    x, y, z = v
    return x, c * y - s * z, s * y + c * z


def _rot_y(c, s, v):
    x, y, z = v
    return c * x + s * z, y, -s * x + c * z


def _rot_z(c, s, v):
    x, y, z = v
    return c * x - s * y, s * x + c * y, z


def reacher3d_fingertip(joint_positions: ArrayT) -> ArrayT:
    """World position of the Reacher3D fingertip from the seven arm joint angles.

    Forward kinematics of the chain in ``assets/reacher3d.xml``: pan (z), lift (y), roll (x),
    elbow flex (y), forearm roll (x), wrist flex (y), wrist roll (x). The wrist roll spins
    about the last link's own axis, so it does not move the fingertip.

    Args:
        joint_positions: arm joint angles, shape ``[*batch, 7]`` (extra trailing entries,
            e.g. a full observation, are ignored), as a torch tensor or a numpy array.

    Returns:
        The fingertip position, shape ``[*batch, 3]``, same array type as the input.

    Examples:
        >>> import torch
        >>> reacher3d_fingertip(torch.zeros(7))  # arm stretched out along +x
        tensor([ 0.9893, -0.1880,  0.0000])
    """
    xp = torch if isinstance(joint_positions, torch.Tensor) else np
    q = joint_positions[..., :7]
    cos, sin = xp.cos(q), xp.sin(q)
    c = [cos[..., i] for i in range(7)]
    s = [sin[..., i] for i in range(7)]
    zero = xp.zeros_like(c[0])

    # Fold the chain from the fingertip back to the shoulder, one body frame at a time.
    v = (zero + _WRIST_TO_TIP, zero, zero)  # tip in the wrist-flex frame (roll q7: no effect)
    v = _rot_y(c[5], s[5], v)
    v = (v[0] + _FOREARM, v[1], v[2])  # tip in the forearm-roll frame
    v = _rot_x(c[4], s[4], v)
    v = _rot_y(c[3], s[3], v)
    v = (v[0] + _UPPER_ARM, v[1], v[2])  # tip in the upper-arm-roll frame
    v = _rot_x(c[2], s[2], v)
    v = _rot_y(c[1], s[1], v)
    v = (v[0] + _SHOULDER_OFFSET, v[1], v[2])  # tip in the shoulder-pan frame
    v = _rot_z(c[0], s[0], v)
    return xp.stack([v[i] + _SHOULDER[i] for i in range(3)], -1)


def reacher3d_reward(observation: ArrayT, action: ArrayT, ctrl_cost_weight: float = 0.01) -> ArrayT:
    """Reacher3D reward, ``-‖fingertip - goal‖² - ctrl_cost_weight · ‖action‖²``.

    The environment evaluates it on the observation reached *after* the step (the Gymnasium
    v5 convention), so in a model rollout pass the predicted next observation.

    Args:
        observation: Reacher3D observations, shape ``[*batch, 17]``: arm joint angles
            ``[0:7]``, goal position ``[7:10]``, arm joint velocities ``[10:17]``.
        action: actions, shape ``[*batch, 7]``.
        ctrl_cost_weight: weight of the squared action norm (PETS: 0.01).

    Returns:
        The reward, shape ``[*batch, 1]``, same array type as ``observation``.

    Examples:
        >>> import torch
        >>> obs = torch.zeros(4, 17)
        >>> obs[:, 7:10] = reacher3d_fingertip(obs)  # goal exactly at the fingertip
        >>> reacher3d_reward(obs, torch.ones(4, 7)).squeeze(-1)
        tensor([-0.0700, -0.0700, -0.0700, -0.0700])
    """
    distance = reacher3d_fingertip(observation) - observation[..., 7:10]
    reward = -(distance**2).sum(-1) - ctrl_cost_weight * (action**2).sum(-1)
    return reward[..., None]


class Reacher3DEnv(MujocoEnv, utils.EzPickle):
    """PETS-style 7-DoF reacher: bring the fingertip to a goal floating in 3D.

    - **Dynamics:** no gravity, no contacts, RK4 with a 0.01 s timestep and ``frame_skip=2``
      (control period 0.02 s). Seven torque motors with ``ctrlrange`` [-20, 20].
    - **Observation** (17, float64): arm joint angles (7), goal position (3), arm joint
      velocities (7).
    - **Reset:** the arm starts at rest in its zero pose (stretched along +x); the goal is
      its default position (0, 0.25, 0) plus independent N(0, ``goal_noise_scale``²) noise
      per axis, drawn from the env's seeded ``np_random``.
    - **Reward:** :func:`reacher3d_reward` of the post-step observation and the action, which
      equals ``-‖fingertip site - goal‖² - 0.01‖a‖²`` of the MuJoCo state.
    - **Termination:** never; use a time limit (PETS: 150 steps, the registered default).

    Args:
        xml_file: MJCF model; defaults to the packaged ``assets/reacher3d.xml``.
        frame_skip: MuJoCo steps per environment step.
        default_camera_config: free-camera settings for rendering.
        goal_noise_scale: standard deviation of the per-axis goal perturbation at reset.
        ctrl_cost_weight: weight of ``‖a‖²`` in the reward.
        **kwargs: forwarded to :class:`gymnasium.envs.mujoco.MujocoEnv` (``render_mode``,
            ``width``, ``height``, ...).

    Examples:
        >>> import gymnasium as gym
        >>> import torchrl_cvae  # registers the env
        >>> env = gym.make("torchrl_cvae/Reacher3D-v0")
        >>> obs, _ = env.reset(seed=0)
        >>> obs.shape, env.action_space.shape, env.spec.max_episode_steps
        ((17,), (7,), 150)
    """

    # render_fps is added per instance (it depends on frame_skip); gym.make reads the modes here.
    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["human", "rgb_array", "depth_array", "rgbd_tuple"]
    }

    def __init__(
        self,
        xml_file: str | None = None,
        frame_skip: int = 2,
        default_camera_config: dict[str, Any] | None = None,
        goal_noise_scale: float = 0.1,
        ctrl_cost_weight: float = 0.01,
        **kwargs: Any,
    ) -> None:
        utils.EzPickle.__init__(
            self,
            xml_file,
            frame_skip,
            default_camera_config,
            goal_noise_scale,
            ctrl_cost_weight,
            **kwargs,
        )
        self._goal_noise_scale = goal_noise_scale
        self._ctrl_cost_weight = ctrl_cost_weight
        observation_space = Box(low=-np.inf, high=np.inf, shape=(17,), dtype=np.float64)
        MujocoEnv.__init__(
            self,
            REACHER3D_ASSET if xml_file is None else xml_file,
            frame_skip,
            observation_space=observation_space,
            default_camera_config=(
                _DEFAULT_CAMERA_CONFIG if default_camera_config is None else default_camera_config
            ),
            **kwargs,
        )
        # Set after MujocoEnv.__init__ so that a non-default frame_skip passes its fps check.
        self.metadata = {**self.metadata, "render_fps": int(np.round(1.0 / self.dt))}
        self._fingertip_site = self.model.site("fingertip").id

    @property
    def goal(self) -> np.ndarray:
        """The current goal position (world frame), shape ``[3]``."""
        return self.data.qpos[7:10].copy()

    @property
    def fingertip(self) -> np.ndarray:
        """The fingertip site's world position from MuJoCo, shape ``[3]``."""
        return self.data.site_xpos[self._fingertip_site].copy()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply ``action`` for ``frame_skip`` MuJoCo steps; never terminates."""
        action = np.asarray(action, dtype=np.float64)
        self.do_simulation(action, self.frame_skip)
        # mj_step leaves positions-derived quantities (site_xpos) one substep stale; refresh
        # them so that `fingertip`, `info` and renders describe the returned state.
        mujoco.mj_kinematics(self.model, self.data)
        observation = self._get_obs()
        reward = float(reacher3d_reward(observation, action, self._ctrl_cost_weight)[0])
        info = {
            "reward_dist": -float(np.sum((self.fingertip - self.goal) ** 2)),
            "reward_ctrl": -self._ctrl_cost_weight * float(np.sum(np.square(action))),
        }
        if self.render_mode == "human":
            self.render()
        # Time limits are Gymnasium's TimeLimit wrapper's job (truncation, not termination).
        return observation, reward, False, False, info

    def reset_model(self) -> np.ndarray:
        """Arm at rest in its zero pose; goal at its default plus Gaussian noise."""
        qpos = self.init_qpos.copy()
        qpos[7:10] += self.np_random.normal(0.0, self._goal_noise_scale, size=3)
        self.set_state(qpos, np.zeros_like(self.init_qvel))
        return self._get_obs()

    def _get_obs(self) -> np.ndarray:
        return np.concatenate([self.data.qpos.flat, self.data.qvel.flat[:7]])
