"""Branched rollouts gated per sample by the world model's uncertainty (M2AC, MACURA).

MBPO keeps every imagined transition of a fixed-length rollout. The gated rollout decides, per
branch and per step, whether the model is trusted: a gate (:class:`~torchrl_cvae.data.MACURAGate`,
:class:`~torchrl_cvae.data.M2ACGate`) reads one uncertainty number per branch, computed at the
branch's (s, a) before the model steps, and a branch it does not keep stops there. Stopped and
terminated branches contribute nothing more, so the transitions returned are only trusted ones.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_cvae.data.branched_rollout import (
    ROLLOUT_CHUNK_SIZE,
    check_chunk_size,
    map_in_chunks,
)
from torchrl_cvae.data.mixed_batch import TRANSITION_KEYS

__all__ = ["RolloutGate", "gated_rollout"]

#: ``(observation [N, d], action [N, a]) -> uncertainty [N]``, higher meaning less trust.
UncertaintyFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


class RolloutGate(Protocol):
    """Decides which live branches go on; stateful gates checkpoint through the state dict."""

    def begin(self, horizon: int) -> None:
        """Called once before each rollout of ``horizon`` steps."""
        ...

    def keep(self, step: int, uncertainty: torch.Tensor, alive: torch.Tensor) -> torch.Tensor:
        """``[B]`` mask of the branches kept at ``step`` (0-based); a subset of ``alive``."""
        ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


@torch.no_grad()
def gated_rollout(
    model_env: EnvBase,
    policy: TensorDictModuleBase,
    start: TensorDictBase,
    horizon: int,
    gate: RolloutGate,
    uncertainty_fn: UncertaintyFn,
    *,
    chunk_size: int | None = ROLLOUT_CHUNK_SIZE,
) -> tuple[TensorDictBase, torch.Tensor]:
    """Roll ``policy`` out up to ``horizon`` steps from ``start``, keeping what ``gate`` trusts.

    After ``gate.begin(horizon)``, at each step the policy acts (sampling, as in
    :func:`~torchrl_cvae.data.branched_rollout`) on the live branches, ``uncertainty_fn`` scores
    their (s, a), the gate picks the kept ones and only those are stepped through ``model_env``.
    A branch that is not kept, or whose step terminates, stops; terminated branches are not
    restarted.

    Keyword Args:
        chunk_size: branches the policy and the model step at a time, as in
            :func:`~torchrl_cvae.data.branched_rollout` (the gate still sees every branch's
            uncertainty at once). ``None``: all at once. Default: :data:`ROLLOUT_CHUNK_SIZE`.

    Returns:
        The kept transitions, a ``[M]`` tensordict with :data:`TRANSITION_KEYS` (``M ≤ B ×
        horizon``), and the share of the ``B`` start states kept at each step, ``[horizon]``.

    Examples:
        >>> from torchrl.data import Unbounded
        >>> from tensordict.nn import TensorDictModule
        >>> from torchrl_cvae import CVAE, CVAEWorldModel
        >>> from torchrl_cvae.data import M2ACGate
        >>> env = CVAEWorldModel(CVAE(3, 1, encoder_cells=(8,), prior_cells=(8,),
        ...                           decoder_cells=(8,)), observation_spec=Unbounded(shape=(3,)),
        ...                      action_spec=Unbounded(shape=(1,)))
        >>> policy = TensorDictModule(lambda obs: obs[..., :1].tanh(), in_keys=["observation"],
        ...                           out_keys=["action"])
        >>> start = TensorDict(observation=torch.randn(8, 3), batch_size=[8])
        >>> out, kept = gated_rollout(env, policy, start, 1, M2ACGate(),
        ...                           lambda obs, action: obs.norm(dim=-1))
        >>> out.shape, kept.tolist()
        (torch.Size([4]), [0.5])
    """
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}.")
    check_chunk_size(chunk_size)  # before any work
    gate.begin(horizon)
    obs = start["observation"].clone()
    num = obs.shape[0]
    alive = torch.ones(num, dtype=torch.bool, device=obs.device)
    pieces, shares = [], []
    with set_exploration_type(ExplorationType.RANDOM):
        for step in range(horizon):
            live = alive.nonzero().squeeze(-1)
            td = map_in_chunks(
                policy, TensorDict(observation=obs[live], batch_size=live.shape), chunk_size
            )
            uncertainty = torch.full((num,), float("inf"), device=obs.device)
            if live.numel():
                uncertainty[live] = uncertainty_fn(td["observation"], td["action"]).reshape(-1)
            kept = gate.keep(step, uncertainty, alive)
            if bool((kept & ~alive).any()):
                raise RuntimeError(f"{type(gate).__name__} kept a branch that had stopped.")
            if not bool(kept.any()):
                if not pieces:  # step one row, keep none: the empty result has the keys
                    pieces.append(model_env.step(td[:1]).select(*TRANSITION_KEYS)[:0])
                shares.extend([0.0] * (horizon - step))
                break
            stepped = map_in_chunks(model_env.step, td[kept[live]], chunk_size)
            pieces.append(stepped.select(*TRANSITION_KEYS))
            shares.append(float(kept.sum()) / num)
            rows = kept.nonzero().squeeze(-1)
            obs[rows] = stepped["next", "observation"]
            alive = kept.clone()
            alive[rows] = ~stepped["next", "terminated"].reshape(-1)
            if not bool(alive.any()):
                shares.extend([0.0] * (horizon - step - 1))
                break
    return torch.cat(pieces), torch.tensor(shares, dtype=torch.float64)
