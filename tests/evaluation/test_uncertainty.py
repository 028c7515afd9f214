"""Uncertainty signals of the CVAE and the ensemble, on models whose answers are known."""

import pytest
import torch
from tensordict import TensorDict

from torchrl_cvae import CVAE, GaussianEnsemble
from torchrl_cvae.evaluation import (
    CVAE_SIGNALS,
    ENSEMBLE_SIGNALS,
    cvae_uncertainty,
    ensemble_uncertainty,
)


def make_cvae():
    torch.manual_seed(0)
    return CVAE(3, 1, latent_dim=2, encoder_cells=(8,), prior_cells=(8,), decoder_cells=(8,))


def test_a_decoder_that_ignores_the_latent_has_no_spread():
    cvae = make_cvae()
    with torch.no_grad():
        cvae.decoder.module.net[0].weight[:, :2] = 0.0  # the decoder input is [z, s, a]
    obs, act = torch.randn(6, 3), torch.randn(6, 1)
    out = cvae_uncertainty(cvae, obs, act, num_draws=5)
    assert set(CVAE_SIGNALS) <= set(out.keys()) and out.batch_size == torch.Size([6])
    torch.testing.assert_close(out["latent_spread"], torch.zeros(6))
    torch.testing.assert_close(out["latent_gjs"], torch.zeros(6), atol=1e-6, rtol=0)
    # the predictive Gaussian is then the decoder's own (normalisers unfitted: identity)
    td = cvae.condition(TensorDict(observation=obs, action=act, batch_size=[6]))
    td["latent"] = torch.zeros(6, 2)
    decoded = cvae.decoder(td)
    torch.testing.assert_close(out["predictive", "loc"], obs + decoded["decoder", "loc"][:, :3])
    torch.testing.assert_close(out["predictive", "scale"], decoded["decoder", "scale"][:, :3])
    torch.testing.assert_close(out["decoder_variance"], decoded["decoder", "scale"].pow(2).mean(-1))
    with torch.no_grad():
        cvae.decoder.module.net[0].weight[:, :2] = 3.0
    assert (cvae_uncertainty(cvae, obs, act, num_draws=5)["latent_spread"] > 1e-4).all()


def test_cvae_signals_are_finite_and_non_negative():
    out = cvae_uncertainty(make_cvae(), torch.randn(32, 3), torch.randn(32, 1))
    for key in CVAE_SIGNALS:
        assert torch.isfinite(out[key]).all() and (out[key] >= 0).all(), key


@pytest.mark.parametrize("signal", CVAE_SIGNALS)
def test_one_signal_alone_equals_it_in_the_full_computation(signal):
    cvae, obs, act = make_cvae(), torch.randn(7, 3), torch.randn(7, 1)
    torch.manual_seed(1)
    full = cvae_uncertainty(cvae, obs, act, num_draws=3)
    torch.manual_seed(1)
    alone = cvae_uncertainty(cvae, obs, act, num_draws=3, signals=[signal])
    assert list(alone.keys()) == [signal]  # no other signal, no predictive Gaussian
    torch.testing.assert_close(alone[signal], full[signal])


def test_requested_signals_are_checked():
    cvae, obs, act = make_cvae(), torch.randn(4, 3), torch.randn(4, 1)
    with pytest.raises(ValueError, match=r"unknown CVAE signals \['gjs'\]; choose from"):
        cvae_uncertainty(cvae, obs, act, signals=["gjs", "latent_gjs"])
    with pytest.raises(ValueError, match="signals must name at least one signal"):
        cvae_uncertainty(cvae, obs, act, signals=[])


def make_ensemble(member_locs):
    ens = GaussianEnsemble(
        3, 1, num_members=3, num_elites=2, num_cells=(8,), weight_decays=(1e-4, 1e-4)
    )
    with torch.no_grad():
        ens.weights[1].zero_()  # constant heads: loc = member's bias, same log-variance
        ens.biases[1].zero_()
        for member, loc in enumerate(member_locs):
            ens.biases[1][member, 0, :4] = loc
    return ens


def test_ensemble_signals_by_hand():
    ens = make_ensemble([0.0, 1.0, 5.0])  # elites 0 and 1: means 0 and 1 in every dimension
    obs = torch.randn(4, 3)
    out = ensemble_uncertainty(ens, obs, torch.randn(4, 1))
    assert set(ENSEMBLE_SIGNALS) <= set(out.keys())
    var = out["aleatoric_variance"]
    torch.testing.assert_close(out["disagreement"], torch.full((4,), 0.25))
    torch.testing.assert_close(out["gjs"], 0.125 / var)  # Δ = 1 at equal variance
    torch.testing.assert_close(out["predictive", "loc"], obs + 0.5)
    expected_scale = (var + 0.25).sqrt()[:, None].expand(4, 3)
    torch.testing.assert_close(out["predictive", "scale"], expected_scale)
    ens.set_elites([0, 2])  # only the elites count
    torch.testing.assert_close(
        ensemble_uncertainty(ens, obs, torch.randn(4, 1))["disagreement"], torch.full((4,), 6.25)
    )


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match=r"observation must be \[N, 3\]"):
        cvae_uncertainty(make_cvae(), torch.randn(4, 2), torch.randn(4, 1))
    with pytest.raises(ValueError, match=r"action must be \[4, 1\]"):
        cvae_uncertainty(make_cvae(), torch.randn(4, 3), torch.randn(5, 1))
    with pytest.raises(ValueError, match="num_draws must be >= 2"):
        cvae_uncertainty(make_cvae(), torch.randn(4, 3), torch.randn(4, 1), num_draws=1)
    one_elite = GaussianEnsemble(
        3, 1, num_members=2, num_elites=1, num_cells=(8,), weight_decays=(1e-4, 1e-4)
    )
    with pytest.raises(ValueError, match="at least 2 elites"):
        ensemble_uncertainty(one_elite, torch.randn(4, 3), torch.randn(4, 1))


def test_a_gate_signal_in_chunks_is_the_signal_of_the_whole_batch():
    from torchrl_cvae.evaluation import uncertainty_signal

    cvae = make_cvae()
    obs, act = torch.randn(10, 3), torch.randn(10, 1)
    whole = uncertainty_signal(cvae, "prior_variance", chunk_size=100)(obs, act)  # no sampling
    chunked = uncertainty_signal(cvae, "prior_variance", chunk_size=3)(obs, act)  # 3 + 3 + 3 + 1
    torch.testing.assert_close(chunked, whole)
    torch.testing.assert_close(whole, cvae_uncertainty(cvae, obs, act)["prior_variance"])
    torch.manual_seed(0)
    ens = GaussianEnsemble(
        3, 1, num_members=3, num_elites=2, num_cells=(8,), weight_decays=(1e-4, 1e-4)
    )
    torch.testing.assert_close(
        uncertainty_signal(ens, "gjs", chunk_size=4)(obs, act),
        ensemble_uncertainty(ens, obs, act)["gjs"],
    )
    with pytest.raises(ValueError, match="chunk_size must be >= 1, got 0"):
        uncertainty_signal(cvae, "prior_variance", chunk_size=0)
