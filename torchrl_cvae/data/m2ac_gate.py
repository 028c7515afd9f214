"""M2AC's per-sample rollout gate: at each step, keep only the most certain share of branches."""

from __future__ import annotations

from typing import Any

import torch

__all__ = ["M2ACGate"]


class M2ACGate:
    """Keep the fraction ``w_h`` of live branches with the lowest uncertainty (Pan et al., 2020).

    M2AC ("Trust the Model When It Is Confident", NeurIPS 2020) keeps, at rollout step ``h``
    (0-based) of a horizon ``H``, the share ``w_h = (H - h) / (2 (H + 1))`` of the branches with
    the smallest uncertainty, and ``w = 0.5`` when ``H = 1``. A branch not kept stops. The rule has
    no state.

    Args:
        horizon: H, the rollout length the shares are computed for (>= 1); :meth:`begin` sets it
            for each rollout. Default: ``1``.

    Examples:
        >>> gate = M2ACGate(horizon=1)  # keep the most certain half
        >>> gate.keep(0, torch.tensor([4.0, 1.0, 3.0, 2.0]), torch.ones(4, dtype=torch.bool))
        tensor([False,  True, False,  True])
    """

    def __init__(self, horizon: int = 1) -> None:
        self.begin(horizon)

    def begin(self, horizon: int) -> None:
        """A rollout of ``horizon`` steps starts: the shares follow its H."""
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}.")
        self.horizon = horizon

    def share(self, step: int) -> float:
        """``w_h``, the share of the live branches kept at step ``step``."""
        if self.horizon == 1:
            return 0.5
        return max(self.horizon - step, 0) / (2.0 * (self.horizon + 1))

    def keep(self, step: int, uncertainty: torch.Tensor, alive: torch.Tensor) -> torch.Tensor:
        """The ``round(w_h · live)`` live branches of lowest uncertainty, as a ``[B]`` mask."""
        live = alive.nonzero().squeeze(-1)
        count = round(self.share(step) * live.numel())
        kept = torch.zeros_like(alive)
        order = uncertainty[live].argsort(stable=True)
        kept[live[order[:count]]] = True
        return kept

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        pass
