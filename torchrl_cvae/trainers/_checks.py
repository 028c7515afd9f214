"""Input checks shared by the world-model trainers (private)."""

from __future__ import annotations

from typing import Any

from tensordict import TensorDictBase

from torchrl_cvae._utils import check_tensor


def check_transitions(
    data: TensorDictBase,
    model: Any,
    where: str,
    *,
    with_targets: bool = True,
) -> TensorDictBase:
    """Flatten ``data`` to ``[N]`` and check it for ``model``; return the model's keys only.

    ``model`` is a world model with ``observation_key``/``action_key``/``next_observation_key``/
    ``reward_key``, ``observation_dim``/``action_dim`` and parameters (the CVAE, the ensemble).
    Every entry must be present, of the model's dtype (int data would be cast silently, float64
    data fail inside the first layer), of the right trailing size, share one batch, be finite, and
    there must be at least one row. Run it before changing any state: a failure inside torch would
    leave the model half-updated.
    """
    if data.batch_size.numel() == 0:
        raise ValueError(
            f"{where}: needs at least one row, got batch size {list(data.batch_size)}."
        )
    if data.ndim != 1:
        data = data.reshape(-1)
    dtype = next(model.parameters()).dtype
    dims = {model.observation_key: model.observation_dim, model.action_key: model.action_dim}
    if with_targets:
        dims.update({model.next_observation_key: model.observation_dim, model.reward_key: 1})
    for key, last_dim in dims.items():
        check_tensor(
            data, key, last_dim=last_dim, dtype=dtype, where=where, batch_shape=data.batch_size
        )
    return data.select(*dims)
