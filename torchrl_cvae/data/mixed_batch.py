"""Exact real/model mixing of SAC batches (MBPO's ``real_ratio``)."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import ReplayBuffer

TRANSITION_KEYS: tuple[NestedKey, ...] = (
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
    ("next", "truncated"),
)
"""The keys of a transition as stored in both buffers and read by SAC."""


def split_batch_size(batch_size: int, real_ratio: float) -> tuple[int, int]:
    """``(n_real, n_model)`` with ``n_real = round(batch_size * real_ratio)``: an exact split.

    Examples:
        >>> split_batch_size(256, 0.05)
        (13, 243)
    """
    if not 0.0 <= real_ratio <= 1.0:
        raise ValueError(f"real_ratio must be in [0, 1], got {real_ratio}.")
    n_real = int(round(batch_size * real_ratio))
    return n_real, batch_size - n_real


def sample_mixed(
    real_buffer: ReplayBuffer,
    model_buffer: ReplayBuffer | None,
    batch_size: int,
    real_ratio: float,
    keys: tuple[NestedKey, ...] = TRANSITION_KEYS,
) -> TensorDictBase:
    """A batch of exactly ``round(batch_size * real_ratio)`` real and the rest model transitions.

    The real rows come first. Unlike TorchRL's ``ReplayBufferEnsemble``, whose mix is random,
    the split is the same in every batch. With an empty (or no) model buffer every row is real,
    so SAC can start before the first model rollout.

    Examples:
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> def buffer(value):
        ...     rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100))
        ...     rb.extend(TensorDict(observation=torch.full((100, 1), value), batch_size=[100]))
        ...     return rb
        >>> batch = sample_mixed(buffer(1.0), buffer(0.0), 20, 0.25, keys=("observation",))
        >>> int(batch["observation"].sum())
        5
    """
    n_real, n_model = split_batch_size(batch_size, real_ratio)
    if model_buffer is None or len(model_buffer) == 0:
        n_real, n_model = batch_size, 0
    parts = []
    if n_real:
        parts.append(real_buffer.sample(n_real).select(*keys))
    if n_model:
        parts.append(model_buffer.sample(n_model).select(*keys))
    return torch.cat(parts, 0) if len(parts) > 1 else parts[0]
