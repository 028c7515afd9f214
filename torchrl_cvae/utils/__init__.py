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
from torchrl_cvae.utils.precision import (
    PRECISIONS,
    autocast,
    cpu_multiplies_bf16,
    float32_outputs,
    warn_if_emulated,
)

__all__ = [
    "PRECISIONS",
    "CheckpointWriteError",
    "CorruptCheckpointError",
    "NonFiniteStateError",
    "autocast",
    "cpu_multiplies_bf16",
    "exit_within",
    "float32_outputs",
    "get_rng_state",
    "load_checkpoint",
    "save_checkpoint",
    "set_rng_state",
    "warn_if_emulated",
]
