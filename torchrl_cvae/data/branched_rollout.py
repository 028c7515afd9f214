"""MBPO's branched rollouts: k model steps from real start states, flattened into transitions."""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_cvae.data.mixed_batch import TRANSITION_KEYS

#: Start states rolled out at a time (see :func:`branched_rollout`'s ``chunk_size``).
ROLLOUT_CHUNK_SIZE = 16384


@torch.no_grad()
def branched_rollout(
    model_env: EnvBase,
    policy: TensorDictModuleBase,
    start: TensorDictBase,
    horizon: int,
    *,
    chunk_size: int | None = ROLLOUT_CHUNK_SIZE,
) -> TensorDictBase:
    """Roll ``policy`` out ``horizon`` steps in ``model_env`` from ``start`` and flatten.

    ``start`` holds ``observation`` of shape ``[B, obs_dim]`` (e.g. a real-buffer sample). The
    policy samples (``ExplorationType.RANDOM``), as MBPO does, and terminated branches restart
    from other start states of their chunk (see :class:`~torchrl_cvae.envs.LearnedModelEnv`), so
    all ``B × k`` transitions are valid. Returns a ``[B * k]`` tensordict with
    :data:`TRANSITION_KEYS`, branch after branch.

    Keyword Args:
        chunk_size: start states rolled out at a time. MBPO rolls out 100,000 at once; the
            activations of a 200-wide layer are then 80 MB, out of cache, and the element-wise
            work (activations, sampling, copies) waits on memory. In chunks the same rollouts
            were 1.27x (CVAE) and 1.28x (ensemble) faster at Hopper sizes, 1 thread
            (``benchmarks/results/world_model_rollouts_chunked_1thread.json``).
            The branches are independent, so chunking changes only which random numbers each
            one draws. ``None``: all at once. Default: :data:`ROLLOUT_CHUNK_SIZE` (16,384).

    Examples:
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Unbounded
        >>> from torchrl_cvae import CVAE, CVAEWorldModel
        >>> env = CVAEWorldModel(CVAE(3, 1, encoder_cells=(8,), prior_cells=(8,), decoder_cells=(8,)),
        ...                      observation_spec=Unbounded(shape=(3,)), action_spec=Unbounded(shape=(1,)))
        >>> from tensordict.nn import TensorDictModule
        >>> policy = TensorDictModule(lambda obs: obs[..., :1].tanh(), in_keys=["observation"],
        ...                           out_keys=["action"])
        >>> out = branched_rollout(env, policy, TensorDict(observation=torch.randn(10, 3),
        ...                                                batch_size=[10]), horizon=2)
        >>> out.shape
        torch.Size([20])
    """
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}.")

    def roll(chunk: TensorDictBase) -> TensorDictBase:
        rollout = model_env.rollout(
            horizon, policy=policy, tensordict=chunk, break_when_any_done=False, set_state=True
        )
        return rollout.select(*TRANSITION_KEYS).reshape(-1).rename(None)

    with set_exploration_type(ExplorationType.RANDOM):
        return map_in_chunks(roll, start.select("observation"), chunk_size)


def check_chunk_size(chunk_size: int | None) -> None:
    if chunk_size is not None and chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1 or None, got {chunk_size}.")


def map_in_chunks(
    fn: Callable[[TensorDictBase], TensorDictBase], batch: TensorDictBase, chunk_size: int | None
) -> TensorDictBase:
    """``fn`` applied to ``batch`` in pieces of ``chunk_size`` along its first dim, the results
    concatenated in order (``None``: one piece).

    A batch no larger than one chunk, an empty one included, is one piece, so that an empty
    batch meets the env's own error.
    """
    check_chunk_size(chunk_size)
    if chunk_size is None or batch.shape[0] <= chunk_size:
        return fn(batch)
    return torch.cat([fn(piece) for piece in batch.split(chunk_size)])


def drop_nonfinite(transitions: TensorDictBase) -> tuple[TensorDictBase, int]:
    """The rows of ``transitions`` whose observation, ``next`` observation and reward are finite.

    A world model can diverge (an unlucky rollout, a bad round of training), and a simulator can
    blow up; such rows must reach neither the model nor the real buffer. Returns the kept rows and
    how many were dropped.

    Examples:
        >>> from tensordict import TensorDict
        >>> rows = TensorDict(observation=torch.zeros(2, 1),
        ...                   next=TensorDict(observation=torch.tensor([[0.0], [float("nan")]]),
        ...                                   reward=torch.zeros(2, 1), batch_size=[2]),
        ...                   batch_size=[2])
        >>> kept, dropped = drop_nonfinite(rows)
        >>> kept.shape, dropped
        (torch.Size([1]), 1)
    """
    finite = (
        torch.isfinite(transitions["observation"]).all(-1)
        & torch.isfinite(transitions["next", "observation"]).all(-1)
        & torch.isfinite(transitions["next", "reward"]).all(-1)
    )
    return transitions[finite], int((~finite).sum())
