"""Run utilities: atomic checkpoints, random-number state, mixed precision, and the exit behind an
error."""

from torchrl_cvae.utils.checkpoint import (
    CheckpointWriteError,
    CorruptCheckpointError,
    NonFiniteStateError,
    get_rng_state,
    load_checkpoint,
    save_checkpoint,
    set_rng_state,
)
from torchrl_cvae.utils.exits import exit_within
from torchrl_cvae.utils.precision import PRECISIONS, autocast, float32_outputs

__all__ = [
    "PRECISIONS",
    "CheckpointWriteError",
    "CorruptCheckpointError",
    "NonFiniteStateError",
    "autocast",
    "exit_within",
    "float32_outputs",
    "get_rng_state",
    "load_checkpoint",
    "save_checkpoint",
    "set_rng_state",
]
