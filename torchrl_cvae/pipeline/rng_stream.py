"""A global random stream of one's own, for runs that share a process (seeds stacked in one)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import torch

from torchrl_cvae.utils import get_rng_state, set_rng_state


class RNGStream:
    """The global RNG states (Python's, NumPy's, torch's CPU and CUDA generators) of one run,
    swapped in around the blocks of that run, so that runs interleaved in one process each draw
    the numbers they would draw alone.

    Entering :meth:`active` installs the stream's states; leaving it saves them back. The states
    of whatever ran before are not restored on exit: every stream installs its own on entry, so
    code between two blocks cannot shift any stream (and a block costs one swap, not two).

    Example:
        >>> import torch
        >>> a, b = RNGStream.seeded(0), RNGStream.seeded(0)
        >>> with a.active():
        ...     first = torch.rand(1)
        >>> with b.active():
        ...     again = torch.rand(1)  # b starts where a started, whatever a drew meanwhile
        >>> bool(first == again)
        True
    """

    def __init__(self, state: dict[str, Any]) -> None:
        self.state = state

    @classmethod
    def seeded(cls, seed: int, base: dict[str, Any] | None = None) -> RNGStream:
        """Python's and NumPy's states of ``base`` (default: the current ones), and torch's
        generators as ``torch.manual_seed(seed)`` leaves them: what a run that seeds torch at its
        start draws from in a process of its own."""
        saved = get_rng_state()
        try:
            set_rng_state(base if base is not None else saved)
            torch.manual_seed(seed)
            return cls(get_rng_state())
        finally:
            set_rng_state(saved)

    @contextmanager
    def active(self, *, torch_only: bool = False) -> Iterator[None]:
        """The stream's states in place around the block. ``torch_only`` swaps only torch's
        generators (a few microseconds instead of a few hundred): for hot inner loops that
        draw from torch alone, such as replay sampling and policy updates."""
        if torch_only:
            torch.set_rng_state(self.state["torch"])
            if "cuda" in self.state and torch.cuda.is_available():
                torch.cuda.set_rng_state_all(self.state["cuda"])
            try:
                yield
            finally:
                self.state["torch"] = torch.get_rng_state()
                if "cuda" in self.state and torch.cuda.is_available():
                    self.state["cuda"] = torch.cuda.get_rng_state_all()
            return
        set_rng_state(self.state)
        try:
            yield
        finally:
            self.state = get_rng_state()
