"""Run utilities: atomic checkpoints and random-number state."""

from torchrl_cvae.utils.checkpoint import (
    CorruptCheckpointError,
    NonFiniteStateError,
    get_rng_state,
    load_checkpoint,
    save_checkpoint,
    set_rng_state,
)

__all__ = [
    "CorruptCheckpointError",
    "NonFiniteStateError",
    "get_rng_state",
    "load_checkpoint",
    "save_checkpoint",
    "set_rng_state",
]
