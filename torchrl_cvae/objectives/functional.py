"""Pure loss math of the paper: Gaussian KL and NLL (eqs. 7-9) and multi-bandwidth RBF MMD² (eq. 10).

No modules, no tensordicts: tensors in, tensors out. Every function documents its shapes and the
reduction it performs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

DEFAULT_MMD_BANDWIDTHS: tuple[float, ...] = (1e-3, 5e-3, 1e-2, 5e-2, 0.1, 1.0, 5.0, 10.0)
"""AMPO's kernel bandwidths (docs/method.md §3)."""

_LOG_2PI = math.log(2.0 * math.pi)


def gaussian_kl(
    loc_q: torch.Tensor, scale_q: torch.Tensor, loc_p: torch.Tensor, scale_p: torch.Tensor
) -> torch.Tensor:
    """KL(N(loc_q, scale_q²) ‖ N(loc_p, scale_p²)) of diagonal Gaussians, summed over the last dim.

    Inputs ``[*batch, d]`` (broadcastable); output ``[*batch]``.

    Examples:
        >>> x = torch.randn(4, 3)
        >>> gaussian_kl(x, torch.ones(4, 3), x, torch.ones(4, 3))
        tensor([0., 0., 0., 0.])
    """
    var_ratio = (scale_q / scale_p).pow(2)
    mahalanobis = ((loc_q - loc_p) / scale_p).pow(2)
    return 0.5 * (var_ratio + mahalanobis - 1.0 - var_ratio.log()).sum(-1)


def geometric_js(
    loc_p: torch.Tensor, scale_p: torch.Tensor, loc_q: torch.Tensor, scale_q: torch.Tensor
) -> torch.Tensor:
    """Geometric Jensen-Shannon divergence (skew ½) of diagonal Gaussians, summed over the last dim.

    Nielsen (2019), "On the Jensen-Shannon symmetrization of distances relying on abstract means",
    arXiv:1904.04017: ``½ KL(p ‖ g) + ½ KL(q ‖ g)`` with ``g`` the normalised geometric mean of
    ``p`` and ``q``, a Gaussian with precision ``½(1/σ_p² + 1/σ_q²)`` and the precision-weighted
    mean of the two locations. Symmetric, zero iff ``p = q``. MACURA (Frauenknecht et al., ICML 2024)
    scores rollouts by its mean over ensemble-member pairs.

    Inputs ``[*batch, d]`` (broadcastable); output ``[*batch]``.

    Examples:
        >>> loc, scale = torch.zeros(2, 3), torch.ones(2, 3)
        >>> geometric_js(loc, scale, loc, scale)
        tensor([0., 0.])
    """
    precision_p, precision_q = scale_p.pow(-2), scale_q.pow(-2)
    precision_g = 0.5 * (precision_p + precision_q)
    loc_g = 0.5 * (precision_p * loc_p + precision_q * loc_q) / precision_g
    scale_g = precision_g.rsqrt()
    kl_p = gaussian_kl(loc_p, scale_p, loc_g, scale_g)
    kl_q = gaussian_kl(loc_q, scale_q, loc_g, scale_g)
    return 0.5 * (kl_p + kl_q)


def gaussian_nll(value: torch.Tensor, loc: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """−log N(value; loc, scale²) of a diagonal Gaussian, summed over the last dim.

    Inputs ``[*batch, d]`` (broadcastable); output ``[*batch]``. Includes the ``log 2π`` constant, so it
    equals ``-Normal(loc, scale).log_prob(value).sum(-1)``.

    Examples:
        >>> gaussian_nll(torch.zeros(1, 1), torch.zeros(1, 1), torch.ones(1, 1))  # 0.5 * log(2π)
        tensor([0.9189])
    """
    return 0.5 * (((value - loc) / scale).pow(2) + 2.0 * scale.log() + _LOG_2PI).sum(-1)


def rbf_kernel(
    x: torch.Tensor, y: torch.Tensor, bandwidths: Sequence[float] | torch.Tensor
) -> torch.Tensor:
    """Sum of RBF kernels ``Σ_σ exp(−‖x_i − y_j‖² / (2σ²))`` between rows: ``[..., n, d], [..., m, d] -> [..., n, m]``."""
    sigmas = torch.as_tensor(bandwidths, dtype=x.dtype, device=x.device)
    # Exact differences, so that equal rows give exactly 0: the expanded form |x|² + |y|² − 2x·y
    # (cdist's default mode too) leaves float32 rounding (~1e-6) there, which the smallest
    # bandwidth (1e-3) turns into a large error on the kernel's diagonal. cdist computes them
    # without an [n, m, d] intermediate (AMPO's features have d = 200), and its gradient at zero
    # distance is 0, hence finite.
    dist = torch.cdist(x, y, compute_mode="donot_use_mm_for_euclid_dist")
    return torch.exp(-dist.pow(2).unsqueeze(-1) / (2.0 * sigmas.pow(2))).sum(-1)


def mmd_rbf(
    x: torch.Tensor,
    y: torch.Tensor,
    bandwidths: Sequence[float] | torch.Tensor = DEFAULT_MMD_BANDWIDTHS,
    *,
    unbiased: bool = True,
) -> torch.Tensor:
    """Squared maximum mean discrepancy between samples ``x [..., n, d]`` and ``y [..., m, d]``.

    Leading dims are batch dims (one MMD² per ensemble member, say): the result has their shape, a
    scalar for plain ``[n, d]`` inputs. The kernel is :func:`rbf_kernel` (a sum over
    ``bandwidths``). The unbiased estimator drops the diagonal terms of the within-sample sums, so
    it can be slightly negative when both samples come from one distribution; the biased
    (V-statistic) estimator is always ≥ 0.

    Examples:
        >>> x = torch.randn(64, 2)
        >>> bool(mmd_rbf(x, x + 3.0) > mmd_rbf(x, torch.randn(64, 2)))
        True
        >>> mmd_rbf(torch.randn(7, 32, 4), torch.randn(7, 16, 4)).shape  # per member
        torch.Size([7])
    """
    if x.ndim < 2 or x.ndim != y.ndim or x.shape[:-2] != y.shape[:-2] or x.shape[-1] != y.shape[-1]:
        raise ValueError(
            f"mmd_rbf expects x [..., n, d] and y [..., m, d] with the same leading dims and d, "
            f"got {list(x.shape)} and {list(y.shape)}."
        )
    n, m = x.shape[-2], y.shape[-2]
    k_xx, k_yy = rbf_kernel(x, x, bandwidths), rbf_kernel(y, y, bandwidths)
    k_xy = rbf_kernel(x, y, bandwidths)
    pair = (-2, -1)
    if unbiased:
        if n < 2 or m < 2:
            raise ValueError(
                f"the unbiased MMD needs at least 2 samples on each side, got {n} and {m}."
            )
        diag_xx = k_xx.diagonal(dim1=-2, dim2=-1).sum(-1)
        diag_yy = k_yy.diagonal(dim1=-2, dim2=-1).sum(-1)
        term_xx = (k_xx.sum(pair) - diag_xx) / (n * (n - 1))
        term_yy = (k_yy.sum(pair) - diag_yy) / (m * (m - 1))
    else:
        term_xx, term_yy = k_xx.mean(pair), k_yy.mean(pair)
    return term_xx + term_yy - 2.0 * k_xy.mean(pair)
