"""Private helpers: input validation with messages that name the key, the expected and the actual value."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey


class MissingKeyError(KeyError):
    """A ``KeyError`` whose message prints as written (``KeyError`` would repr-quote it)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


def check_tensor(
    tensordict: TensorDictBase,
    key: NestedKey,
    *,
    last_dim: int,
    dtype: torch.dtype | None = None,
    where: str,
    batch_shape: torch.Size | None = None,
    nonempty: str | None = None,
) -> torch.Tensor:
    """Return ``tensordict[key]`` after checking presence, trailing size, dtype and finiteness.

    Raises ``KeyError`` for a missing key and ``ValueError`` for a wrong shape, dtype or a non-finite
    entry (not while :func:`torch.compile` traces); every message names ``where`` the check ran,
    the key, and what was expected. With ``nonempty`` (what one entry is, e.g. ``"start
    state"``), an empty batch raises ``ValueError`` too.
    """
    if key not in tensordict.keys(include_nested=True):
        present = sorted(str(k) for k in tensordict.keys(include_nested=True, leaves_only=True))
        raise MissingKeyError(f"{where}: missing key {key!r}; the tensordict holds {present}.")
    value = tensordict.get(key)
    if value.ndim == 0 or value.shape[-1] != last_dim:
        raise ValueError(
            f"{where}: {key!r} must have shape [*batch, {last_dim}], got {list(value.shape)}."
        )
    if batch_shape is not None and value.shape[:-1] != batch_shape:
        raise ValueError(
            f"{where}: {key!r} has batch shape {list(value.shape[:-1])}, expected {list(batch_shape)}."
        )
    if nonempty is not None and value.shape[:-1].numel() == 0:
        raise ValueError(
            f"{where} needs at least one {nonempty}, got batch shape {list(value.shape[:-1])} "
            f"(no entries) for {key!r}."
        )
    if dtype is not None and value.dtype != dtype:
        raise ValueError(f"{where}: {key!r} must have dtype {dtype}, got {value.dtype}.")
    # Skipped while torch.compile traces: the data-dependent branch would split the graph (and
    # sync) at every input; the trainers that compile their losses check all data beforehand.
    if (
        value.is_floating_point()
        and not torch.compiler.is_compiling()
        and not torch.isfinite(value).all()
    ):
        bad = int((~torch.isfinite(value)).sum())
        raise ValueError(f"{where}: {key!r} holds {bad} non-finite value(s) (NaN or inf).")
    return value
