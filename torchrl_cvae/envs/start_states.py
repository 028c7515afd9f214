"""Where a world model's start states come from when a reset is not given any."""

from __future__ import annotations

from typing import Union

import torch
from tensordict import TensorDictBase
from torchrl.data import ReplayBuffer

#: A source of real start states: a tensor ``[N, obs_dim]`` of observations, or a TensorDict or
#: a replay buffer whose entries hold the observation key.
StartStateSource = Union[torch.Tensor, TensorDictBase, ReplayBuffer]


class StartStates:
    """Real start states, drawn uniformly at random with a given generator.

    A replay buffer is read as it is at each draw, so a world model that holds the real buffer
    starts from every real state collected so far.

    Args:
        source: a tensor ``[N, obs_dim]``, or a TensorDict or replay buffer with ``observation_key``.
        observation_key: the key of the observation in a TensorDict or buffer.
        observation_dim: ``obs_dim``, checked against a tensor source.

    Examples:
        >>> states = StartStates(torch.arange(6.0).reshape(3, 2), "observation", 2)
        >>> states.draw(4, generator=torch.Generator().manual_seed(0), device="cpu").shape
        torch.Size([4, 2])
    """

    def __init__(
        self, source: StartStateSource, observation_key: str, observation_dim: int
    ) -> None:
        if isinstance(source, torch.Tensor):
            if source.ndim != 2 or source.shape[-1] != observation_dim:
                raise ValueError(
                    f"start states must be a tensor [N, {observation_dim}] of observations, got "
                    f"shape {list(source.shape)}."
                )
        elif not isinstance(source, (TensorDictBase, ReplayBuffer)):
            raise TypeError(
                "start states must be a tensor [N, obs_dim], a TensorDict or a replay buffer "
                f"holding {observation_key!r}, got {type(source).__name__}."
            )
        self.source, self.observation_key = source, observation_key

    def __len__(self) -> int:
        return self.source.shape[0] if isinstance(self.source, torch.Tensor) else len(self.source)

    def draw(
        self, n: int, *, generator: torch.Generator | None, device: torch.device | str
    ) -> torch.Tensor:
        """``n`` observations ``[n, obs_dim]`` drawn uniformly with replacement."""
        size = len(self)
        if size == 0:
            raise ValueError(
                "the world model's start-state source is empty: add real states first."
            )
        gen_device = generator.device if generator is not None else device
        index = torch.randint(size, (n,), generator=generator, device=gen_device)
        if isinstance(self.source, torch.Tensor):
            rows = self.source[index.to(self.source.device)]
        else:  # a TensorDict or a buffer's storage indexes with a CPU index on any device
            rows = self.source[index.cpu()].get(self.observation_key)
        return rows.to(device)
