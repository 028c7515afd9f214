import pytest
import torch

from torchrl_cvae.modules import GaussianMLP


class TestGaussianMLP:
    @pytest.mark.parametrize("batch", [(), (4,), (2, 3)])
    def test_shapes(self, batch):
        net = GaussianMLP(5, 2, num_cells=(8,))
        loc, scale = net(torch.randn(*batch, 3), torch.randn(*batch, 2))
        assert loc.shape == scale.shape == (*batch, 2)

    def test_scale_is_bounded_for_extreme_inputs(self):
        net = GaussianMLP(3, 4, num_cells=(8,), min_log_var=-10.0, max_log_var=0.5)
        with torch.no_grad():
            net.net[-1].bias.fill_(0.0)
        _, scale = net(torch.randn(100, 3) * 1e4)
        log_var = 2 * scale.log()
        assert torch.isfinite(scale).all() and (scale > 0).all()
        assert (log_var <= 0.5 + 1e-4).all() and (log_var >= -10.0 - 1e-4).all()

    def test_bounds_learnable_and_penalty(self):
        net = GaussianMLP(3, 4, num_cells=(8,))
        assert net.max_log_var.requires_grad
        assert net.bound_penalty().item() == pytest.approx(4 * (0.5 + 10.0))
        fixed = GaussianMLP(3, 4, num_cells=(8,), learn_bounds=False)
        assert "max_log_var" not in dict(fixed.named_parameters())

    def test_wrong_input_size(self):
        with pytest.raises(ValueError, match=r"totalling 5 features, got \[\[4, 3\]\]"):
            GaussianMLP(5, 2, num_cells=(8,))(torch.randn(4, 3))

    def test_bad_bounds(self):
        with pytest.raises(ValueError, match="must be below"):
            GaussianMLP(3, 2, min_log_var=1.0, max_log_var=0.0)
