"""Environments: the CVAE world model as a TorchRL env, and the paper's tasks."""

from torchrl_cvae.envs.cvae_world_model import CVAEWorldModel
from torchrl_cvae.envs.ensemble_world_model import EnsembleWorldModel
from torchrl_cvae.envs.learned_model_env import LearnedModelEnv
from torchrl_cvae.envs.nonfinite_guard import NonFiniteGuard
from torchrl_cvae.envs.reacher3d import Reacher3DEnv, reacher3d_fingertip, reacher3d_reward
from torchrl_cvae.envs.tasks import (
    PAPER_MAX_EPISODE_STEPS,
    REACHER3D_ID,
    TASKS,
    TaskSpec,
    get_task,
    register_envs,
)
from torchrl_cvae.envs.termination import (
    TerminationFn,
    get_termination_fn,
    hopper_termination,
    inverted_pendulum_termination,
    no_termination,
)

__all__ = [
    "CVAEWorldModel",
    "EnsembleWorldModel",
    "LearnedModelEnv",
    "NonFiniteGuard",
    "TerminationFn",
    "PAPER_MAX_EPISODE_STEPS",
    "REACHER3D_ID",
    "TASKS",
    "Reacher3DEnv",
    "TaskSpec",
    "get_task",
    "get_termination_fn",
    "hopper_termination",
    "inverted_pendulum_termination",
    "no_termination",
    "reacher3d_fingertip",
    "reacher3d_reward",
    "register_envs",
]
