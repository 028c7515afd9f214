import pytest
import torch

from torchrl_cvae.modules import Normalizer


class TestNormalizer:
    def test_identity_before_fit(self):
        x = torch.randn(5, 3)
        assert torch.equal(Normalizer(3)(x), x)

    def test_fit_standardises_and_inverts(self):
        x = torch.randn(1000, 3) * torch.tensor([1.0, 10.0, 0.1]) + torch.tensor([5.0, -2.0, 0.0])
        norm = Normalizer(3)
        norm.fit(x)
        z = norm(x)
        torch.testing.assert_close(z.mean(0), torch.zeros(3), atol=1e-5, rtol=0)
        torch.testing.assert_close(z.std(0), torch.ones(3), atol=1e-4, rtol=0)
        torch.testing.assert_close(norm.denormalize(z), x, atol=1e-4, rtol=1e-5)

    def test_constant_feature_is_floored(self):
        x = torch.cat([torch.randn(100, 1), torch.full((100, 1), 3.0)], dim=1)
        norm = Normalizer(2, min_std=1e-3)
        norm.fit(x)
        assert torch.isfinite(norm(x)).all()
        assert norm.std[1] == pytest.approx(1e-3)

    def test_disabled_stays_identity(self):
        norm = Normalizer(2, enabled=False)
        norm.fit(torch.randn(50, 2) * 7)
        x = torch.randn(4, 2)
        assert torch.equal(norm(x), x)

    def test_state_dict_round_trip(self):
        a, b = Normalizer(3), Normalizer(3)
        a.fit(torch.randn(100, 3) * 4 + 1)
        b.load_state_dict(a.state_dict())
        x = torch.randn(6, 3)
        assert torch.equal(a(x), b(x))

    def test_bad_shape(self):
        with pytest.raises(
            ValueError, match=r"expected data of shape \[\*batch, 3\], got \[10, 2\]"
        ):
            Normalizer(3).fit(torch.randn(10, 2))
