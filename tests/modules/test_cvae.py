import pytest
import torch
from tests._helpers import make_tiny_cvae, make_transitions
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_cvae import CVAE


class TestCVAE:
    def test_default_sizes_follow_the_paper(self):
        cvae = CVAE(11, 3)
        assert cvae.latent_dim == 14
        enc = [m for m in cvae.encoder.module.net if isinstance(m, torch.nn.Linear)]
        dec = [m for m in cvae.decoder.module.net if isinstance(m, torch.nn.Linear)]
        assert [m.out_features for m in enc] == [200, 200, 200, 2 * 14]
        assert [m.out_features for m in dec] == [200, 200, 2 * 12]
        assert enc[0].in_features == 11 + 3 + 11 + 1
        assert isinstance(cvae.prior.module.net[1], torch.nn.SiLU)

    @pytest.mark.parametrize("batch", [(), (4,), (2, 3)])
    def test_training_path_keys_and_shapes(self, batch):
        cvae = make_tiny_cvae(latent_dim=5)
        out = cvae(make_transitions(batch))
        assert out["cvae", "condition"].shape == (*batch, 5)
        assert out["cvae", "target"].shape == (*batch, 4)
        for key in [("posterior", "loc"), ("posterior", "scale"), "latent"]:
            assert out[key].shape == (*batch, 5)
        for key in [("decoder", "loc"), ("decoder", "scale")]:
            assert out[key].shape == (*batch, 4)
        assert (out["posterior", "scale"] > 0).all()

    @pytest.mark.parametrize("batch", [(), (4,), (2, 3)])
    def test_step_module_keys_and_shapes(self, batch):
        cvae = make_tiny_cvae()
        td = make_transitions(batch).exclude("next")
        out = cvae.step_module(td)
        assert out["prediction", "observation"].shape == (*batch, 3)
        assert out["prediction", "reward"].shape == (*batch, 1)
        assert ("next", "observation") not in out.keys(True)

    def test_random_versus_deterministic_sampling(self):
        cvae = make_tiny_cvae()
        td = make_transitions((16,)).exclude("next")
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            a = cvae.step_module(td.clone())["prediction", "observation"]
            b = cvae.step_module(td.clone())["prediction", "observation"]
        c = cvae.step_module(td.clone())["prediction", "observation"]  # no type set: RANDOM
        with set_exploration_type(ExplorationType.RANDOM):
            d = cvae.step_module(td.clone())["prediction", "observation"]
        assert torch.equal(a, b)
        assert not torch.allclose(a, c) and not torch.allclose(c, d)

    def test_deterministic_prediction_is_observation_plus_denormalised_mean(self):
        cvae = make_tiny_cvae()
        data = make_transitions((64,))
        cvae.fit_normalizers(data)
        td = data.exclude("next")
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            out = cvae.step_module(td.clone())
        x = cvae.target_normalizer.denormalize(out["decoder", "loc"])
        torch.testing.assert_close(out["prediction", "observation"], td["observation"] + x[:, :3])
        torch.testing.assert_close(out["prediction", "reward"], x[:, 3:])

    def test_fit_normalizers_uses_deltas_and_rewards(self):
        cvae = make_tiny_cvae()
        data = make_transitions((500,))
        cvae.fit_normalizers(data)
        delta = data["next", "observation"] - data["observation"]
        torch.testing.assert_close(cvae.target_normalizer.mean[:3], delta.mean(0))
        torch.testing.assert_close(cvae.target_normalizer.mean[3:], data["next", "reward"].mean(0))

    def test_state_dict_lists_each_parameter_once_and_round_trips(self):
        a, b = make_tiny_cvae(), make_tiny_cvae()
        a.fit_normalizers(make_transitions((50,)))
        state = a.state_dict()
        # each tensor under one name only (no module registered twice under two paths)
        assert len({v.data_ptr() for v in state.values()}) == len(state)
        assert not any(k.startswith("_") for k in state)
        b.load_state_dict(a.state_dict())
        td = make_transitions((5,)).exclude("next")
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            torch.testing.assert_close(
                a.step_module(td.clone())["prediction", "observation"],
                b.step_module(td.clone())["prediction", "observation"],
            )

    def test_bad_dims(self):
        with pytest.raises(ValueError, match="must be positive"):
            CVAE(0, 1)
        with pytest.raises(ValueError, match="latent_dim must be positive"):
            CVAE(2, 1, latent_dim=0)
