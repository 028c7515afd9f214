"""Known termination functions for model rollouts, one per task family.

A world model predicts the next observation and the reward; whether the episode ends is
decided by a known function of the transition, as in MBPO (Janner et al., 2019). Every
function here has the same signature::

    fn(observation, action, next_observation) -> terminated

with inputs of shape ``[*batch, dim]`` and a ``torch.bool`` output of shape ``[*batch, 1]``
(TorchRL's ``"terminated"`` shape). They only ever report *termination*: time-limit
truncation is the environment's business and never appears here.

The rules reproduce Gymnasium 1.x's v5 environments (``gymnasium/envs/mujoco/*_v5.py``) as
far as the observation allows; see each function for the corner cases.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

__all__ = [
    "TERMINATION_FNS",
    "TerminationFn",
    "get_termination_fn",
    "hopper_termination",
    "inverted_pendulum_termination",
    "no_termination",
]

TerminationFn = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]
"""``fn(observation, action, next_observation) -> terminated``, bool of shape ``[*batch, 1]``."""


def no_termination(
    observation: torch.Tensor, action: torch.Tensor, next_observation: torch.Tensor
) -> torch.Tensor:
    """Never terminates (Reacher, Reacher3D, Pusher, Swimmer).

    Examples:
        >>> import torch
        >>> no_termination(torch.zeros(5, 8), torch.zeros(5, 2), torch.zeros(5, 8)).shape
        torch.Size([5, 1])
    """
    return torch.zeros(
        (*next_observation.shape[:-1], 1), dtype=torch.bool, device=next_observation.device
    )


def inverted_pendulum_termination(
    observation: torch.Tensor, action: torch.Tensor, next_observation: torch.Tensor
) -> torch.Tensor:
    """InvertedPendulum-v5: terminated iff ``|pole angle| > 0.2`` or the observation is not finite.

    The observation is ``(cart x, pole angle, cart velocity, pole angular velocity)``; the rule
    is exactly Gymnasium's, so it agrees with the env on every step.

    Examples:
        >>> import torch
        >>> next_obs = torch.tensor([[0.0, 0.1, 0.0, 0.0], [0.0, -0.3, 0.0, 0.0]])
        >>> inverted_pendulum_termination(None, None, next_obs).squeeze(-1)
        tensor([False,  True])
    """
    not_finite = ~torch.isfinite(next_observation).all(-1, keepdim=True)
    return not_finite | (next_observation[..., 1:2].abs() > 0.2)


def hopper_termination(
    observation: torch.Tensor, action: torch.Tensor, next_observation: torch.Tensor
) -> torch.Tensor:
    """Hopper-v5: terminated iff the hopper is not healthy.

    With the default observation ``(z, angle, 3 joint angles, 6 velocities)`` = ``qpos[1:]``
    followed by ``clip(qvel, -10, 10)``, Gymnasium's healthy check is
    ``z > 0.7``, ``|angle| < 0.2`` and ``|state_vector()[2:]| < 100`` element-wise, i.e. on
    ``qpos[2:]`` (``obs[1:5]``) and on the raw, unclipped ``qvel``. So this function
    terminates when any of these holds:

    - a value of ``next_observation`` is not finite;
    - ``z <= 0.7``;
    - ``|angle| >= 0.2``;
    - ``|obs[1:]| >= 100``.

    Corner case: the env clips velocities to ±10 in the observation, so a raw velocity of
    100 or more is invisible here and the last rule can only fire on the joint angles. In
    practice the angle rule fires first (``|angle| >= 0.2`` long before any joint angle or
    velocity reaches 100); ``tests/envs/test_termination.py`` checks agreement on every
    step of random-policy rollouts.

    Examples:
        >>> import torch
        >>> next_obs = torch.zeros(3, 11)
        >>> next_obs[:, 0] = torch.tensor([1.25, 0.6, 1.25])  # height
        >>> next_obs[2, 1] = 0.25  # torso angle
        >>> hopper_termination(None, None, next_obs).squeeze(-1)
        tensor([False,  True,  True])
    """
    height, angle = next_observation[..., 0:1], next_observation[..., 1:2]
    not_finite = ~torch.isfinite(next_observation).all(-1, keepdim=True)
    # NaN compares False everywhere, so it is caught by `not_finite` alone.
    too_large = (next_observation[..., 1:].abs() >= 100).any(-1, keepdim=True)
    return not_finite | too_large | (height <= 0.7) | (angle.abs() >= 0.2)


TERMINATION_FNS: dict[str, TerminationFn] = {
    "none": no_termination,
    "inverted_pendulum": inverted_pendulum_termination,
    "hopper": hopper_termination,
}


def get_termination_fn(name: str | None) -> TerminationFn:
    """Look up a termination function by its config name.

    Args:
        name: one of ``"inverted_pendulum"``, ``"hopper"``, ``"none"``; ``None`` means
            ``"none"``.

    Returns:
        The function, with the signature described in :mod:`torchrl_cvae.envs.termination`.

    Raises:
        ValueError: for an unknown name; the message lists the valid names.

    Examples:
        >>> get_termination_fn("hopper") is hopper_termination
        True
        >>> get_termination_fn(None) is no_termination
        True
    """
    key = "none" if name is None else name
    try:
        return TERMINATION_FNS[key]
    except KeyError:
        raise ValueError(
            f"Unknown termination function {name!r}; valid names are "
            f"{sorted(TERMINATION_FNS)} (or None for 'none')."
        ) from None
