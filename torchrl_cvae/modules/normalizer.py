"""Feature-wise standardisation whose statistics live in the module's state dict."""

from __future__ import annotations

import torch
from torch import nn


class Normalizer(nn.Module):
    """Standardises the last dimension: ``(x - mean) / std``, with statistics refit on demand.

    The statistics are buffers, so they travel with ``state_dict()`` and ``.to(device)``; a fresh
    normaliser is the identity. ``std`` is floored at ``min_std`` so that a constant feature
    (e.g. a fixed goal coordinate) does not blow up.

    Args:
        num_features: size of the last dimension.

    Keyword Args:
        min_std: floor applied to the fitted standard deviation. Default: ``1e-6``.
        enabled: if ``False``, :meth:`fit` is a no-op and the module stays the identity.

    Examples:
        >>> norm = Normalizer(3)
        >>> x = torch.randn(100, 3) * 5 + 2
        >>> norm.fit(x)
        >>> norm(x).mean(0).abs().max() < 1e-5
        tensor(True)
        >>> torch.allclose(norm.denormalize(norm(x)), x, atol=1e-5)
        True
    """

    def __init__(self, num_features: int, *, min_std: float = 1e-6, enabled: bool = True) -> None:
        super().__init__()
        if num_features <= 0:
            raise ValueError(f"num_features must be positive, got {num_features}.")
        self.num_features = num_features
        self.min_std = min_std
        self.enabled = enabled
        self.register_buffer("mean", torch.zeros(num_features))
        self.register_buffer("std", torch.ones(num_features))

    @torch.no_grad()
    def fit(self, data: torch.Tensor) -> None:
        """Refit ``mean`` and ``std`` on ``data`` of shape ``[*batch, num_features]``."""
        if not self.enabled:
            return
        if data.shape[-1] != self.num_features:
            raise ValueError(
                f"Normalizer.fit: expected data of shape [*batch, {self.num_features}], "
                f"got {list(data.shape)}."
            )
        flat = data.reshape(-1, self.num_features).to(self.mean)
        if flat.shape[0] < 2:
            raise ValueError(f"Normalizer.fit needs at least 2 samples, got {flat.shape[0]}.")
        self.mean.copy_(flat.mean(0))
        self.std.copy_(flat.std(0).clamp_min(self.min_std))

    def forward(self, data: torch.Tensor) -> torch.Tensor:
        return (data - self.mean) / self.std

    def denormalize(self, data: torch.Tensor) -> torch.Tensor:
        """Map standardised values back to the original units."""
        return data * self.std + self.mean

    def extra_repr(self) -> str:
        return f"num_features={self.num_features}, enabled={self.enabled}"
