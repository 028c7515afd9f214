"""Atomic checkpoints and the random-number state of a run."""

from __future__ import annotations

import contextlib
import errno
import os
import random
from typing import Any

import numpy as np
import torch


class NonFiniteStateError(RuntimeError):
    """Raised instead of writing a checkpoint that holds NaN or inf."""


class CorruptCheckpointError(ValueError):
    """A checkpoint file that exists but cannot be read (truncated, or not a checkpoint)."""


def _non_finite_paths(obj: Any, prefix: str = "") -> list[str]:
    if isinstance(obj, torch.Tensor):
        return [prefix] if obj.is_floating_point() and not torch.isfinite(obj).all() else []
    if hasattr(obj, "items") and hasattr(obj, "keys"):  # dicts and TensorDicts
        return [p for k, v in obj.items() for p in _non_finite_paths(v, f"{prefix}/{k}")]
    if isinstance(obj, (list, tuple)):
        return [p for i, v in enumerate(obj) for p in _non_finite_paths(v, f"{prefix}/{i}")]
    return []


class CheckpointWriteError(OSError):
    """A checkpoint that could not be written (a full disk, say); the previous one is intact."""


def save_checkpoint(path: str, state: dict[str, Any]) -> None:
    """Write ``state`` to ``path`` atomically: to ``path + '.tmp'``, then rename over ``path``.

    A crash during the write leaves the previous checkpoint intact; a write that fails (a full
    disk: ``ENOSPC``) removes its temporary file and raises :class:`CheckpointWriteError`,
    saying what to free. A state holding any non-finite floating-point tensor is never written
    (:class:`NonFiniteStateError`).

    Examples:
        >>> import tempfile
        >>> path = os.path.join(tempfile.mkdtemp(), "ckpt.pt")
        >>> save_checkpoint(path, {"w": torch.ones(2)})
        >>> load_checkpoint(path)["w"]
        tensor([1., 1.])
    """
    bad = _non_finite_paths(state)
    if bad:
        raise NonFiniteStateError(f"refusing to checkpoint non-finite values at {bad[:5]}.")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp"
    try:
        with open(tmp, "wb") as f:
            torch.save(state, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as err:  # a full disk, a quota, a vanished mount: never half a file
        with contextlib.suppress(OSError):
            os.remove(tmp)
        what = f"cannot write the checkpoint {path} ({err.strerror or err}); the previous one is intact."
        if err.errno in (errno.ENOSPC, errno.EDQUOT):
            what += (
                f" The disk is full: free space under {os.path.dirname(os.path.abspath(path))} "
                "(kept checkpoint_*.pt files, finished runs' checkpoint.pt, old sweeps), then "
                "resume with resume=auto."
            )
        raise CheckpointWriteError(err.errno, what) from err


def load_checkpoint(path: str) -> dict[str, Any]:
    """Load a checkpoint written by :func:`save_checkpoint` (it holds numpy RNG states, so it is
    unpickled in full: load only checkpoints you wrote).

    A missing file raises ``FileNotFoundError``; a file that cannot be read (truncated by a full
    disk, say) raises :class:`CorruptCheckpointError` naming it.
    """
    if not os.path.exists(path):
        raise FileNotFoundError(f"no checkpoint at {path}; run without resume=true to start anew.")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:  # torch raises RuntimeError, EOFError, UnpicklingError, ... by cause
        raise CorruptCheckpointError(
            f"{path} is truncated or not a checkpoint ({type(err).__name__}: "
            f"{str(err).strip().splitlines()[0] if str(err).strip() else 'no detail'})."
        ) from err
    if not isinstance(state, dict):
        raise CorruptCheckpointError(
            f"{path} holds a {type(state).__name__}, not a checkpoint dict."
        )
    return state


def get_rng_state() -> dict[str, Any]:
    """Python, NumPy and torch (CPU and, if present, CUDA) random states."""
    state = dict(python=random.getstate(), numpy=np.random.get_state(), torch=torch.get_rng_state())
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    """Restore the states returned by :func:`get_rng_state`."""
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
