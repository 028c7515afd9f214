import itertools
import math

import pytest
import torch
from torch.distributions import Normal, kl_divergence

from torchrl_cvae.objectives import gaussian_kl, gaussian_nll, geometric_js, mmd_rbf, rbf_kernel


class TestGaussianKL:
    def test_matches_torch_distributions(self):
        lq, lp = torch.randn(5, 4), torch.randn(5, 4)
        sq, sp = torch.rand(5, 4) + 0.1, torch.rand(5, 4) + 0.1
        expected = kl_divergence(Normal(lq, sq), Normal(lp, sp)).sum(-1)
        torch.testing.assert_close(gaussian_kl(lq, sq, lp, sp), expected)

    def test_zero_for_identical(self):
        loc, scale = torch.randn(3, 2), torch.rand(3, 2) + 0.5
        torch.testing.assert_close(gaussian_kl(loc, scale, loc, scale), torch.zeros(3))

    def test_hand_computed(self):
        # KL(N(1, 2²) || N(0, 1)) = 0.5 * (4 + 1 - 1 - log 4)
        value = gaussian_kl(
            torch.ones(1, 1), 2 * torch.ones(1, 1), torch.zeros(1, 1), torch.ones(1, 1)
        )
        assert value.item() == pytest.approx(0.5 * (4 + 1 - 1 - math.log(4)))


class TestGaussianNLL:
    def test_hand_computed(self):
        # x = 3, N(1, 2²): 0.5 * ((3 - 1)² / 4 + log 4 + log 2π) = 0.5 * (1 + log 4 + log 2π)
        value = gaussian_nll(torch.tensor([[3.0]]), torch.tensor([[1.0]]), torch.tensor([[2.0]]))
        assert value.item() == pytest.approx(0.5 * (1 + math.log(4) + math.log(2 * math.pi)))

    def test_matches_torch_distributions(self):
        x, loc, scale = torch.randn(6, 3), torch.randn(6, 3), torch.rand(6, 3) + 0.1
        torch.testing.assert_close(
            gaussian_nll(x, loc, scale), -Normal(loc, scale).log_prob(x).sum(-1)
        )


def naive_mmd(x, y, sigmas, unbiased):
    def k(a, b):
        return sum(math.exp(-float(((a - b) ** 2).sum()) / (2 * s**2)) for s in sigmas)

    n, m = len(x), len(y)
    pairs = (
        (lambda r: itertools.permutations(range(r), 2))
        if unbiased
        else (lambda r: itertools.product(range(r), repeat=2))
    )
    xx = sum(k(x[i], x[j]) for i, j in pairs(n)) / (n * (n - 1) if unbiased else n * n)
    yy = sum(k(y[i], y[j]) for i, j in pairs(m)) / (m * (m - 1) if unbiased else m * m)
    xy = sum(k(x[i], y[j]) for i in range(n) for j in range(m)) / (n * m)
    return xx + yy - 2 * xy


class TestMMD:
    sigmas = (0.5, 1.0, 5.0)

    @pytest.mark.parametrize("unbiased", [True, False])
    def test_equals_naive_double_loop(self, unbiased):
        x, y = torch.randn(7, 3, dtype=torch.float64), torch.randn(5, 3, dtype=torch.float64) + 0.5
        expected = naive_mmd(x, y, self.sigmas, unbiased)
        assert mmd_rbf(x, y, self.sigmas, unbiased=unbiased).item() == pytest.approx(
            expected, rel=1e-9
        )

    def test_zero_for_identical_samples(self):
        x = torch.randn(256, 4)
        assert mmd_rbf(x, x, self.sigmas, unbiased=False).item() == pytest.approx(0.0, abs=1e-5)
        # unbiased: zero in expectation for two samples of one distribution (and may be negative)
        same = mmd_rbf(x, torch.randn(256, 4), self.sigmas).item()
        shifted = mmd_rbf(x, torch.randn(256, 4) + 1.0, self.sigmas).item()
        assert abs(same) < 0.02 * shifted

    def test_increases_with_shift(self):
        x, y = torch.randn(128, 2), torch.randn(128, 2)
        values = [mmd_rbf(x, y + shift, self.sigmas).item() for shift in (0.0, 0.5, 1.0, 2.0)]
        assert values == sorted(values) and values[-1] > 10 * abs(values[0])

    def test_kernel_is_sum_over_bandwidths(self):
        x, y = torch.randn(3, 2), torch.randn(4, 2)
        k = rbf_kernel(x, y, (1.0, 2.0))
        d2 = torch.cdist(x, y).pow(2)
        torch.testing.assert_close(k, torch.exp(-d2 / 2) + torch.exp(-d2 / 8))

    def test_gradient_finite_at_identical_points(self):
        x = torch.zeros(4, 2, requires_grad=True)
        mmd_rbf(x, torch.randn(4, 2)).backward()
        assert torch.isfinite(x.grad).all()

    def test_float32_matches_float64_with_the_default_bandwidths(self):
        # The smallest default bandwidth (1e-3) sees any rounding left in a zero distance.
        gen = torch.Generator().manual_seed(0)
        x = torch.randn(64, 4, generator=gen, dtype=torch.float64)
        y = torch.randn(64, 4, generator=gen, dtype=torch.float64)
        for unbiased in (False, True):
            single = mmd_rbf(x.float(), y.float(), unbiased=unbiased).double()
            double = mmd_rbf(x, y, unbiased=unbiased)
            # the unbiased value is near 0 (one distribution): compare it absolutely
            torch.testing.assert_close(single, double, rtol=1e-5, atol=1e-6 if unbiased else 0.0)

    def test_self_distance_is_exactly_zero(self):
        x = torch.randn(64, 4)
        diagonal = rbf_kernel(x, x, (1e-3,)).diagonal()
        assert torch.equal(diagonal, torch.ones(64))

    def test_gradient_finite_and_accurate_when_samples_share_rows(self):
        gen = torch.Generator().manual_seed(0)
        x = torch.randn(32, 4, generator=gen, dtype=torch.float64)
        y = torch.cat([x[:16], torch.randn(16, 4, generator=gen, dtype=torch.float64)])
        grads = []
        for dtype in (torch.float32, torch.float64):
            leaf = x.to(dtype).requires_grad_()
            mmd_rbf(leaf, y.to(dtype), unbiased=False).backward()
            grads.append(leaf.grad.double())
        assert torch.isfinite(grads[0]).all()
        torch.testing.assert_close(grads[0], grads[1], rtol=1e-4, atol=1e-5)

    def test_bad_shapes(self):
        with pytest.raises(ValueError, match=r"x \[..., n, d\] and y \[..., m, d\]"):
            mmd_rbf(torch.randn(4, 2), torch.randn(4, 3))
        with pytest.raises(ValueError, match="the same leading dims"):
            mmd_rbf(torch.randn(3, 4, 2), torch.randn(2, 4, 2))

    def test_leading_dims_are_batch_dims(self):
        x, y = torch.randn(3, 10, 4), torch.randn(3, 12, 4) + 1.0
        for unbiased in (True, False):
            batched = mmd_rbf(x, y, unbiased=unbiased)
            one_by_one = torch.stack([mmd_rbf(a, b, unbiased=unbiased) for a, b in zip(x, y)])
            torch.testing.assert_close(batched, one_by_one)
        with pytest.raises(ValueError, match="at least 2 samples"):
            mmd_rbf(torch.randn(1, 2), torch.randn(4, 2))


class TestGeometricJS:
    def test_hand_computed_and_symmetric(self):
        # equal scales: the geometric mean sits halfway, each KL is (Δ/2)² / 2
        value = geometric_js(torch.zeros(1), torch.ones(1), torch.ones(1), torch.ones(1))
        torch.testing.assert_close(value, torch.tensor(0.125))
        # equal means, scales 1 and 2: precision of g is (1 + 1/4) / 2
        var_g = 1 / 0.625
        kl_p = 0.5 * (1 / var_g - 1 - math.log(1 / var_g))
        kl_q = 0.5 * (4 / var_g - 1 - math.log(4 / var_g))
        value = geometric_js(torch.zeros(1), torch.ones(1), torch.zeros(1), torch.full((1,), 2.0))
        torch.testing.assert_close(value, torch.tensor(0.5 * (kl_p + kl_q)))
        p = (torch.randn(4, 3), torch.rand(4, 3) + 0.5)
        q = (torch.randn(4, 3), torch.rand(4, 3) + 0.5)
        torch.testing.assert_close(geometric_js(*p, *q), geometric_js(*q, *p))  # symmetric
