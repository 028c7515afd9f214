"""The paper's six tasks: what each environment is, and how to register the one we ship.

:data:`TASKS` describes the benchmark tasks of the CVAE-MBRL paper (InvertedPendulum, Reacher,
Reacher3D, Pusher, Swimmer, Hopper): Gymnasium id, observation and action sizes, Gymnasium's
default episode length and the name of the termination function used in model rollouts
(see :func:`torchrl_cvae.envs.termination.get_termination_fn`). Training hyper-parameters
live in ``torchrl_cvae/pipeline/conf/task/*.yaml``, not here.

Reacher3D is the only task Gymnasium lacks; :func:`register_envs` registers it as
:data:`REACHER3D_ID` and runs on ``import torchrl_cvae``.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym

__all__ = [
    "PAPER_MAX_EPISODE_STEPS",
    "REACHER3D_ID",
    "TASKS",
    "TaskSpec",
    "get_task",
    "register_envs",
]

REACHER3D_ID = "torchrl_cvae/Reacher3D-v0"
"""Gymnasium id of :class:`torchrl_cvae.envs.reacher3d.Reacher3DEnv`."""

PAPER_MAX_EPISODE_STEPS = 150
"""The paper's "maximum horizon of 150", applied to every task by the ``paper`` preset."""


@dataclass(frozen=True)
class TaskSpec:
    """Static facts about one benchmark task.

    Args:
        name: the task's config name (``pipeline/conf/task/<name>.yaml``).
        env_id: Gymnasium environment id.
        observation_dim: size of the flat observation.
        action_dim: size of the action.
        default_max_episode_steps: the episode length Gymnasium registers for ``env_id``.
        termination: name of the rollout termination function
            (:func:`~torchrl_cvae.envs.termination.get_termination_fn`).

    Examples:
        >>> spec = get_task("hopper")
        >>> spec.env_id, spec.observation_dim, spec.action_dim, spec.termination
        ('Hopper-v5', 11, 3, 'hopper')
    """

    name: str
    env_id: str
    observation_dim: int
    action_dim: int
    default_max_episode_steps: int
    termination: str


TASKS: dict[str, TaskSpec] = {
    spec.name: spec
    for spec in (
        TaskSpec("inverted_pendulum", "InvertedPendulum-v5", 4, 1, 1000, "inverted_pendulum"),
        TaskSpec("reacher", "Reacher-v5", 10, 2, 50, "none"),
        TaskSpec("reacher3d", REACHER3D_ID, 17, 7, PAPER_MAX_EPISODE_STEPS, "none"),
        TaskSpec("pusher", "Pusher-v5", 23, 7, 100, "none"),
        TaskSpec("swimmer", "Swimmer-v5", 8, 2, 1000, "none"),
        TaskSpec("hopper", "Hopper-v5", 11, 3, 1000, "hopper"),
    )
}
"""The paper's six tasks: config name -> :class:`TaskSpec`."""


def get_task(name: str) -> TaskSpec:
    """Return the :class:`TaskSpec` of task ``name``.

    Raises:
        ValueError: for an unknown name; the message lists the valid names.

    Examples:
        >>> get_task("reacher3d").env_id
        'torchrl_cvae/Reacher3D-v0'
    """
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"Unknown task {name!r}; valid tasks are {sorted(TASKS)}.") from None


def register_envs() -> None:
    """Register Reacher3D with Gymnasium as :data:`REACHER3D_ID`; calling it again is a no-op.

    The entry point is a string, so registering imports neither MuJoCo nor the env module.
    The registered time limit is PETS's 150 steps; pass ``max_episode_steps=`` to
    ``gym.make`` (or TorchRL's ``GymEnv``) to change it.

    Examples:
        >>> import gymnasium as gym
        >>> register_envs()
        >>> gym.spec("torchrl_cvae/Reacher3D-v0").max_episode_steps
        150
    """
    if REACHER3D_ID in gym.registry:
        return
    gym.register(
        id=REACHER3D_ID,
        entry_point="torchrl_cvae.envs.reacher3d:Reacher3DEnv",
        max_episode_steps=PAPER_MAX_EPISODE_STEPS,
    )
