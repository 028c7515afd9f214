"""A transform that ends an episode of the real env when a step returns NaN or inf."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs.transforms import Transform


class NonFiniteGuard(Transform):
    """Truncate the episode at a step whose observation or reward is not finite.

    A simulator blow-up or a faulty wrapper can return NaN or inf. Fed back to the policy, the
    bad observation would give a NaN action (or a distribution error) and corrupt the rest of
    the episode; stored, it would poison the replay buffer and the world model. This transform
    marks such a step ``truncated`` and ``done``, so that a collector resets the env before the
    policy sees the bad observation; the transition itself is still returned, for the caller to
    drop and count (:func:`~torchrl_cvae.data.drop_nonfinite`). Episodes that
    stay finite are untouched, so the guard changes nothing in a healthy run.

    Args:
        keys: the ``next`` entries to check. Default: ``("observation", "reward")``.

    Examples:
        >>> from torchrl.envs import DoubleToFloat, GymEnv, TransformedEnv
        >>> env = TransformedEnv(GymEnv("InvertedPendulum-v5"), DoubleToFloat())
        >>> env = env.append_transform(NonFiniteGuard())
        >>> td = env.reset()
        >>> env.step(td.set("action", torch.zeros(1)))["next", "truncated"]
        tensor([False])
    """

    def __init__(self, keys: Sequence[NestedKey] = ("observation", "reward")) -> None:
        super().__init__(in_keys=list(keys), out_keys=[])

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        bad = None
        for key in self.in_keys:
            value = next_tensordict.get(key)
            flags = ~torch.isfinite(value).reshape(*next_tensordict.batch_size, -1).all(-1)
            bad = flags if bad is None else bad | flags
        if bad is not None and bad.any():
            bad = bad.unsqueeze(-1)
            for key in ("truncated", "done"):
                next_tensordict.set(key, next_tensordict.get(key) | bad)
        return next_tensordict
