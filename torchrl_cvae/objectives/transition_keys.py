"""The input keys every world-model loss reads a transition through."""

from __future__ import annotations

from dataclasses import dataclass

from tensordict.utils import NestedKey

__all__ = ["TransitionKeys"]


@dataclass
class TransitionKeys:
    """Input keys of a world-model loss, remappable with ``set_keys`` (TorchRL's ``_AcceptedKeys``).

    The world-model losses (:class:`~torchrl_cvae.objectives.ELBOLoss`,
    :class:`~torchrl_cvae.objectives.EnsembleNLLLoss`, ...) read a transition (s_t, a_t, s_{t+1},
    r_{t+1}) through these keys, so one home holds their defaults.

    Attributes:
        observation: s_t. Default ``"observation"``.
        action: a_t. Default ``"action"``.
        next_observation: s_{t+1}. Default ``("next", "observation")``.
        reward: r_{t+1}. Default ``("next", "reward")``.

    Examples:
        >>> keys = TransitionKeys(reward="r")
        >>> keys.observation, keys.next_observation, keys.reward
        ('observation', ('next', 'observation'), 'r')
    """

    observation: NestedKey = "observation"
    action: NestedKey = "action"
    next_observation: NestedKey = ("next", "observation")
    reward: NestedKey = ("next", "reward")
