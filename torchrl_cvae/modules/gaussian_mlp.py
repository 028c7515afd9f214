"""An MLP that outputs a diagonal Gaussian with a bounded, never-zero variance.

Also the pieces every Gaussian head of the world models shares (the CVAE's and the ensemble's):
MBPO's soft clamp of the log-variance between learnable bounds, its bound penalty, and the switch
between sampling and returning the mean.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn
from torch.nn import functional as F
from torchrl.envs.utils import ExplorationType, exploration_type

__all__ = ["GaussianMLP", "log_var_bound_penalty", "sampling_is_random", "soft_clamp_log_var"]


def sampling_is_random() -> bool:
    """Whether Gaussian heads should sample (``RANDOM`` or unset) or return their mean."""
    return exploration_type() in (None, ExplorationType.RANDOM)


def soft_clamp_log_var(
    raw_log_var: torch.Tensor, min_log_var: torch.Tensor, max_log_var: torch.Tensor
) -> torch.Tensor:
    """MBPO's smooth clamp of a raw log-variance between (learnable) bounds.

    ``lv = max - softplus(max - raw)``, then ``lv = min + softplus(lv - min)``: smooth, finite for
    any finite input, within ``[min, max + log(1 + e^(min - max))]``, and gradients reach both
    bounds (Janner et al. 2019, arXiv:1906.08253; Chua et al. 2018, arXiv:1805.12114). The bounds
    broadcast against ``raw_log_var``.

    Examples:
        >>> raw = torch.tensor([-1e4, 0.0, 1e4])
        >>> soft_clamp_log_var(raw, torch.tensor(-10.0), torch.tensor(0.5)).round(decimals=3)
        tensor([-10.0000,  -0.4740,   0.5000])
    """
    log_var = max_log_var - F.softplus(max_log_var - raw_log_var)
    return min_log_var + F.softplus(log_var - min_log_var)


def log_var_bound_penalty(min_log_var: torch.Tensor, max_log_var: torch.Tensor) -> torch.Tensor:
    """``sum(max_log_var) - sum(min_log_var)``: MBPO adds it (weight 0.01) to keep the bounds tight.

    Examples:
        >>> log_var_bound_penalty(torch.full((2,), -10.0), torch.full((2,), 0.5))
        tensor(21.)
    """
    return max_log_var.sum() - min_log_var.sum()


class GaussianMLP(nn.Module):
    """MLP ``inputs -> (loc, scale)`` of a diagonal Gaussian, MBPO-style variance bounds.

    The inputs are concatenated along the last dimension. The raw log-variance is soft-clamped
    between learnable bounds (initialised at ``max_log_var`` / ``min_log_var``)::

        log_var = max_lv - softplus(max_lv - raw);  log_var = min_lv + softplus(log_var - min_lv)

    so the scale is smooth, strictly positive and finite for any input: nothing here can return a
    zero or NaN variance. :meth:`bound_penalty` (``sum(max_lv) - sum(min_lv)``) is the term MBPO adds
    with a small weight to keep the learnable bounds tight.

    Args:
        in_features: total size of the concatenated inputs.
        out_features: size of the Gaussian.

    Keyword Args:
        num_cells: hidden layer widths. Default: ``(200, 200, 200)``.
        activation_class: hidden activation. Default: :class:`torch.nn.SiLU` (MBPO's swish).
        min_log_var: initial lower log-variance bound. Default: ``-10``.
        max_log_var: initial upper log-variance bound. Default: ``0.5``.
        learn_bounds: make the bounds trainable parameters. Default: ``True``.

    Shapes: each input ``[*batch, d_i]`` with ``sum(d_i) == in_features``; outputs ``[*batch, out_features]``.

    Examples:
        >>> net = GaussianMLP(5, 2, num_cells=(16, 16))
        >>> loc, scale = net(torch.randn(7, 3), torch.randn(7, 2))
        >>> loc.shape, bool((scale > 0).all())
        (torch.Size([7, 2]), True)
    """

    def __init__(
        self,
        in_features: int,
        out_features: int,
        *,
        num_cells: Sequence[int] = (200, 200, 200),
        activation_class: type[nn.Module] = nn.SiLU,
        min_log_var: float = -10.0,
        max_log_var: float = 0.5,
        learn_bounds: bool = True,
    ) -> None:
        super().__init__()
        if in_features <= 0 or out_features <= 0:
            raise ValueError(
                f"in_features and out_features must be positive, got {in_features}, {out_features}."
            )
        if not min_log_var < max_log_var:
            raise ValueError(
                f"min_log_var ({min_log_var}) must be below max_log_var ({max_log_var})."
            )
        self.in_features = in_features
        self.out_features = out_features
        layers: list[nn.Module] = []
        width = in_features
        for cells in num_cells:
            layers += [nn.Linear(width, cells), activation_class()]
            width = cells
        layers.append(nn.Linear(width, 2 * out_features))
        self.net = nn.Sequential(*layers)
        max_lv = torch.full((out_features,), float(max_log_var))
        min_lv = torch.full((out_features,), float(min_log_var))
        if learn_bounds:
            self.max_log_var = nn.Parameter(max_lv)
            self.min_log_var = nn.Parameter(min_lv)
        else:
            self.register_buffer("max_log_var", max_lv)
            self.register_buffer("min_log_var", min_lv)

    def forward(self, *inputs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = inputs[0] if len(inputs) == 1 else torch.cat(inputs, dim=-1)
        if x.shape[-1] != self.in_features:
            raise ValueError(
                f"GaussianMLP expects inputs totalling {self.in_features} features, "
                f"got {[list(t.shape) for t in inputs]}."
            )
        # float32 from here on: under bf16 autocast only the matmuls above run in bfloat16
        loc, raw_log_var = self.net(x).float().chunk(2, dim=-1)
        log_var = soft_clamp_log_var(raw_log_var, self.min_log_var, self.max_log_var)
        return loc, torch.exp(0.5 * log_var)

    def bound_penalty(self) -> torch.Tensor:
        """``sum(max_log_var) - sum(min_log_var)``: small when the learnable bounds are tight."""
        return log_var_bound_penalty(self.min_log_var, self.max_log_var)
