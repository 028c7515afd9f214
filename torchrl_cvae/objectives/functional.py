"""Pure loss math of the paper: Gaussian KL and NLL (eqs. 7-9) and multi-bandwidth RBF MMD² (eq. 10).

Also SAC's losses with any leading batch dims (seeds stacked in one update). No modules, no
tensordicts: tensors in, tensors out. Every function documents its shapes and the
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


# SAC v2 (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications",
# arXiv:1812.05905), as torchrl's SACLoss computes it (num_qvalue_nets critics, TD(0), a learned
# temperature), for any leading batch dims ``[...]`` (a seed dim, say): each function reduces
# over the sample dim B only, so the losses of different leading indices never mix.


def sac_td0_target(
    reward: torch.Tensor,
    terminated: torch.Tensor,
    next_q: torch.Tensor,
    next_log_prob: torch.Tensor,
    alpha: torch.Tensor,
    gamma: float | torch.Tensor,
) -> torch.Tensor:
    """The soft TD(0) target ``r + γ (1 − terminated) min_n (Q'_n(s', a') − α log π(a'|s'))``.

    ``reward`` and ``terminated`` (bool) ``[..., B]``, the target critics ``next_q``
    ``[..., N, B]`` at the next state and its freshly sampled action, whose log-probability is
    ``next_log_prob [..., B]``; ``alpha [...]``. Output ``[..., B]``. Only ``terminated`` stops the
    bootstrap (a time-out still bootstraps). Call it without gradients, as the target is fixed.

    Examples:
        >>> r, term = torch.tensor([[1.0, 1.0]]), torch.tensor([[False, True]])
        >>> next_q = torch.tensor([[[2.0, 2.0], [3.0, 3.0]]])  # [1 seed, N=2, B=2]
        >>> sac_td0_target(r, term, next_q, torch.zeros(1, 2), torch.ones(1), 0.5)
        tensor([[2., 1.]])
    """
    soft_value = next_q - (alpha[..., None, None] * next_log_prob.unsqueeze(-2))
    next_value = soft_value.amin(-2)
    return reward + gamma * (~terminated).int() * next_value


def sac_critic_loss(
    q: torch.Tensor, target: torch.Tensor, loss_function: str = "l2"
) -> tuple[torch.Tensor, torch.Tensor]:
    """The critics' regression loss ``mean_B Σ_n d(Q_n(s, a), target)`` and the TD error.

    ``q [..., N, B]``, ``target [..., B]``; ``d`` is ``"l2"`` (squared error), ``"l1"`` or
    ``"smooth_l1"``. Returns the loss ``[...]`` and ``max_n |Q_n − target|`` ``[..., B]``
    (SACLoss' priority), detached.

    Examples:
        >>> loss, td = sac_critic_loss(torch.tensor([[[1.0], [3.0]]]), torch.tensor([[2.0]]))
        >>> loss, td
        (tensor([2.]), tensor([[1.]]))
    """
    target = target.unsqueeze(-2).expand_as(q)
    if loss_function == "l2":
        distance = torch.nn.functional.mse_loss(q, target, reduction="none")
    elif loss_function == "l1":
        distance = torch.nn.functional.l1_loss(q, target, reduction="none")
    elif loss_function == "smooth_l1":
        distance = torch.nn.functional.smooth_l1_loss(q, target, reduction="none")
    else:
        raise ValueError(f"loss_function must be 'l2', 'l1' or 'smooth_l1', got {loss_function!r}.")
    td_error = (q - target).abs().detach().amax(-2)
    return distance.sum(-2).mean(-1), td_error


def sac_actor_loss(
    q_pi: torch.Tensor, log_prob: torch.Tensor, alpha: torch.Tensor
) -> torch.Tensor:
    """The policy loss ``mean_B (α log π(ã|s) − min_n Q_n(s, ã))`` for reparameterised ``ã``.

    ``q_pi [..., N, B]`` (critics with detached weights, so this loss trains the actor only),
    ``log_prob [..., B]``, ``alpha [...]`` (detached). Output ``[...]``.

    Examples:
        >>> sac_actor_loss(torch.tensor([[[1.0], [2.0]]]), torch.tensor([[0.5]]), torch.ones(1))
        tensor([-0.5000])
    """
    return (alpha.unsqueeze(-1) * log_prob - q_pi.amin(-2)).mean(-1)


def sac_alpha_loss(
    log_alpha: torch.Tensor, log_prob: torch.Tensor, target_entropy: float | torch.Tensor
) -> torch.Tensor:
    """The temperature loss ``mean_B −log α · (log π(ã|s) + H̄)``; ``log_prob [..., B]`` detached.

    ``log_alpha [...]``, ``target_entropy`` a number or ``[...]``. Output ``[...]``: its gradient
    raises α while the policy's entropy is below the target ``H̄``.

    Examples:
        >>> sac_alpha_loss(torch.ones(1), torch.tensor([[1.0, 2.0]]), -2.0)  # entropy -1.5 > -2
        tensor([0.5000])
    """
    target_entropy = torch.as_tensor(target_entropy, dtype=log_prob.dtype, device=log_prob.device)
    if target_entropy.ndim:
        target_entropy = target_entropy.unsqueeze(-1)
    return (-log_alpha.unsqueeze(-1) * (log_prob + target_entropy)).mean(-1)
