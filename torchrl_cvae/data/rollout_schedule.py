"""MBPO's rollout-length schedule."""

from __future__ import annotations

from collections.abc import Sequence


def rollout_length(epoch: int, schedule: Sequence[int]) -> int:
    """k for ``epoch`` from ``schedule = [epoch_a, epoch_b, k_a, k_b]``, as in MBPO.

    k is ``k_a`` up to ``epoch_a``, ``k_b`` from ``epoch_b`` on, and linear (rounded down) in
    between. The paper uses k = 1 throughout (``[1, 15, 1, 1]``).

    Examples:
        >>> [rollout_length(e, [20, 100, 1, 5]) for e in (0, 20, 60, 100, 500)]
        [1, 1, 3, 5, 5]
    """
    if len(schedule) != 4:
        raise ValueError(f"schedule must be [epoch_a, epoch_b, k_a, k_b], got {list(schedule)}.")
    epoch_a, epoch_b, k_a, k_b = (int(v) for v in schedule)
    if epoch <= epoch_a:
        return k_a
    if epoch >= epoch_b:
        return k_b
    return int(k_a + (epoch - epoch_a) / (epoch_b - epoch_a) * (k_b - k_a))
