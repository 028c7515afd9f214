"""MACURA's per-sample rollout gate: a branch stops once its uncertainty crosses an adaptive bar."""

from __future__ import annotations

from collections import deque
from typing import Any

import torch

__all__ = ["MACURAGate"]


class MACURAGate:
    """Keep a branch while its uncertainty stays under κ (Frauenknecht et al., ICML 2024).

    At the first step of every rollout batch, ``ξ`` times the ``ζ``-quantile of that step's
    uncertainty over the batch is appended to a history of at most ``history`` values; κ is the
    history's mean. At every step a branch is kept while ``u < κ`` and it has been kept at every
    step before (the caller's ``alive``). MACURA's own settings: ``history=2000``, ``H_max = 10``,
    and a per-task ξ (Hopper ξ = 30 with ζ = 90; Walker 0.3 / 95).

    Args:
        xi: ξ, the multiplier of the quantile (> 0).
        zeta: ζ, the quantile in percent, in ``(0, 100]``.

    Keyword Args:
        history: how many past first-step bars κ averages. Default: ``2000``.

    Examples:
        >>> gate = MACURAGate(xi=1.0, zeta=50.0)
        >>> u = torch.tensor([1.0, 2.0, 3.0, 4.0])
        >>> gate.keep(0, u, torch.ones(4, dtype=torch.bool))  # κ = median = 2.5
        tensor([ True,  True, False, False])
        >>> gate.threshold
        2.5
    """

    def __init__(self, xi: float, zeta: float, *, history: int = 2000) -> None:
        if xi <= 0:
            raise ValueError(f"xi must be > 0, got {xi}.")
        if not 0 < zeta <= 100:
            raise ValueError(f"zeta must be in (0, 100], got {zeta}.")
        if history < 1:
            raise ValueError(f"history must be >= 1, got {history}.")
        self.xi, self.zeta = float(xi), float(zeta)
        self._bars: deque[float] = deque(maxlen=history)

    @property
    def threshold(self) -> float:
        """κ, the mean of the past first-step bars (``inf`` before the first rollout)."""
        return sum(self._bars) / len(self._bars) if self._bars else float("inf")

    def begin(self, horizon: int) -> None:
        """A rollout starts (its length does not change the rule)."""

    def keep(self, step: int, uncertainty: torch.Tensor, alive: torch.Tensor) -> torch.Tensor:
        """The branches kept at rollout step ``step`` (0-based): ``alive & (u < κ)``, ``[B]``."""
        if step == 0 and bool(alive.any()):
            quantile = torch.quantile(uncertainty[alive].double(), self.zeta / 100.0)
            self._bars.append(self.xi * float(quantile))
        return alive & (uncertainty < self.threshold)

    def state_dict(self) -> dict[str, Any]:
        return dict(bars=list(self._bars))

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._bars.clear()
        self._bars.extend(float(b) for b in state["bars"])
