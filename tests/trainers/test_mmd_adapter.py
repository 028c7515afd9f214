"""MMDAdapter: the CVAE's eq. 10 and AMPO's ensemble MMD move only what they should."""

import copy

import pytest
import torch
from tests._helpers import make_tiny_cvae, make_transitions

from torchrl_cvae.modules import GaussianEnsemble
from torchrl_cvae.trainers import CVAEModelTrainer, EnsembleModelTrainer, MMDAdapter


def shifted(real):
    model = real.exclude("next").clone()
    model["observation"] = model["observation"] + 2.0  # simulated states off the real ones
    return model


def snapshot(module):
    return {k: v.clone() for k, v in module.state_dict().items()}


def changed(before, module):
    return {k for k, v in module.state_dict().items() if not torch.equal(v, before[k])}


def test_cvae_adaptation_reduces_mmd_and_moves_only_the_prior():
    cvae = make_tiny_cvae()
    real = make_transitions((256,))
    CVAEModelTrainer(cvae, max_epochs=2, batch_size=64).train(real)
    before = {name: snapshot(getattr(cvae, name)) for name in ("encoder", "prior", "decoder")}
    metrics = MMDAdapter(cvae, lr=1e-2, batch_size=64).adapt(real, shifted(real), steps=60)
    assert metrics["mmd_last"] < 0.5 * metrics["mmd_first"] and metrics["adapt_steps"] == 60
    assert not changed(before["encoder"], cvae.encoder)
    assert not changed(before["decoder"], cvae.decoder)
    assert changed(before["prior"], cvae.prior)


def test_cvae_prior_and_encoder_moves_both():
    cvae = make_tiny_cvae()
    real = make_transitions((128,))
    before = {name: snapshot(getattr(cvae, name)) for name in ("encoder", "prior", "decoder")}
    MMDAdapter(cvae, lr=1e-2, batch_size=32, update="prior_and_encoder").adapt(
        real, shifted(real), steps=3
    )
    assert changed(before["encoder"], cvae.encoder) and changed(before["prior"], cvae.prior)
    assert not changed(before["decoder"], cvae.decoder)


def make_ensemble():
    return GaussianEnsemble(
        3, 2, num_members=3, num_elites=2, num_cells=(16, 16), weight_decays=(0.0, 0.0, 0.0)
    )


def test_ampo_adaptation_reduces_mmd_and_moves_only_the_hidden_layers():
    ensemble = make_ensemble()
    real = make_transitions((256,))
    EnsembleModelTrainer(ensemble, max_epochs=2, batch_size=64).train(real)
    before = snapshot(ensemble)
    metrics = MMDAdapter(ensemble, lr=1e-2, batch_size=64).adapt(real, shifted(real), steps=60)
    assert metrics["mmd_last"] < 0.5 * metrics["mmd_first"]
    moved = changed(before, ensemble)
    hidden = {f"weights.{i}" for i in range(2)} | {f"biases.{i}" for i in range(2)}
    assert moved == hidden, moved  # never the output heads, bounds, normalisers or elites


def test_ampo_loss_is_the_root_of_the_summed_member_mmds():
    from tensordict import TensorDict

    from torchrl_cvae.objectives import MMDLoss
    from torchrl_cvae.objectives.functional import mmd_rbf

    ensemble = make_ensemble()
    real = make_transitions((32,))
    model = shifted(make_transitions((24,)))
    out = MMDLoss(ensemble)(TensorDict(real=real, model=model))
    h_real = ensemble.features(real["observation"], real["action"])
    h_model = ensemble.features(model["observation"], model["action"])
    by_hand = sum(mmd_rbf(h_real[e], h_model[e]) for e in range(3)).clamp_min(1e-6).sqrt()
    torch.testing.assert_close(out["mmd"], by_hand)


@pytest.mark.parametrize("make_model", [make_tiny_cvae, make_ensemble], ids=["cvae", "ensemble"])
def test_bad_input_is_refused_before_any_state_change(make_model):
    model = make_model()
    adapter = MMDAdapter(model, batch_size=8)
    real = make_transitions((100,))
    simulated = real.exclude("next")
    before = copy.deepcopy(model.state_dict())
    cases = [
        (real, simulated[:0], r"argument 'model': needs at least one row, got batch size \[0\]"),
        (real[:0], simulated, r"argument 'real': needs at least one row, got batch size \[0\]"),
        (
            real,
            simulated.double(),
            "argument 'model': 'observation' must have dtype torch.float32, got torch.float64",
        ),
        (
            real.clone().set("action", real["action"].long()),
            simulated,
            "argument 'real': 'action' must have dtype torch.float32, got torch.int64",
        ),
    ]
    for real_arg, model_arg, message in cases:
        with pytest.raises(ValueError, match="MMDAdapter.adapt, " + message):
            adapter.adapt(real_arg, model_arg, steps=2)
    with pytest.raises(ValueError, match="steps must be >= 0"):
        adapter.adapt(real, simulated, steps=-1)
    for key, value in model.state_dict().items():
        assert torch.equal(value, before[key]), key
    assert not adapter.optimizer.state_dict()["state"]


def test_state_dict_round_trip_gives_the_same_next_steps():
    real = make_transitions((64,))
    runs = []
    for restore in (False, True):
        torch.manual_seed(0)
        cvae = make_tiny_cvae()
        adapter = MMDAdapter(cvae, batch_size=16)
        adapter.adapt(real, shifted(real), steps=3)
        if restore:
            state, weights = copy.deepcopy(adapter.state_dict()), copy.deepcopy(cvae.state_dict())
            cvae = make_tiny_cvae()
            cvae.load_state_dict(weights)
            adapter = MMDAdapter(cvae, batch_size=16)
            adapter.load_state_dict(state)
        torch.manual_seed(1)
        runs.append(adapter.adapt(real, shifted(real), steps=3))
    assert runs[0] == runs[1]
