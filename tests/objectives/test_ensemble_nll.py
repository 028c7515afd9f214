import math

import pytest
import torch
from tensordict import TensorDict

from torchrl_cvae import CVAE
from torchrl_cvae.modules import GaussianEnsemble
from torchrl_cvae.objectives import EnsembleNLLLoss, gaussian_nll

OBS, ACT, E = 3, 2, 4


def make_ensemble():
    return GaussianEnsemble(
        OBS, ACT, num_members=E, num_elites=2, num_cells=(16,), weight_decays=(1e-3, 2e-3)
    )


def transitions(*batch):
    obs = torch.randn(*batch, OBS)
    return TensorDict(
        observation=obs,
        action=torch.randn(*batch, ACT),
        next=TensorDict(
            observation=obs + torch.randn(*batch, OBS),
            reward=torch.randn(*batch, 1),
            batch_size=batch,
        ),
        batch_size=batch,
    )


def loss_terms(loss, td):
    return {k: v for k, v in loss(td).items() if k.startswith("loss_")}


class TestEnsembleNLLLoss:
    def test_outputs(self):
        out = EnsembleNLLLoss(make_ensemble())(transitions(E, 8))
        assert set(out.keys()) == {
            "loss_nll",
            "loss_bounds",
            "loss_weight_decay",
            "nll",
            "mse",
            "nll_per_member",
            "mse_per_member",
        }
        assert out["nll_per_member"].shape == out["mse_per_member"].shape == (E,)
        assert not out["nll"].requires_grad and out["loss_nll"].requires_grad

    def test_values_by_hand(self):
        ens = make_ensemble()
        td = transitions(E, 8)
        out = EnsembleNLLLoss(ens, bound_coeff=0.05, weight_decay_coeff=2.0)(td)
        obs, nxt, rew = td["observation"], td["next", "observation"], td["next", "reward"]
        target = torch.cat([nxt - obs, rew], -1)  # fresh normalisers: identity
        loc, log_var = ens(torch.cat([obs, td["action"]], -1))
        mbpo = ((loc - target).pow(2) * torch.exp(-log_var) + log_var).mean(-1)  # [E, 8]
        torch.testing.assert_close(out["loss_nll"], mbpo.mean(1).sum())
        nll = gaussian_nll(target, loc, torch.exp(0.5 * log_var))
        torch.testing.assert_close(out["nll_per_member"], nll.mean(1).detach())
        # MBPO's term is the NLL rescaled: 2/d NLL - log 2π
        torch.testing.assert_close(mbpo, 2 * nll / (OBS + 1) - math.log(2 * math.pi))
        torch.testing.assert_close(out["loss_bounds"], 0.05 * ens.bound_penalty())
        torch.testing.assert_close(out["loss_weight_decay"], 2.0 * ens.weight_decay_loss())
        torch.testing.assert_close(
            out["mse_per_member"], (loc - target).pow(2).mean((1, 2)).detach()
        )

    def test_member_rows_route_to_their_member(self):
        ens = make_ensemble()
        loss = EnsembleNLLLoss(ens)
        td = transitions(E, 8)

        def grads(data):
            ens.zero_grad()
            loss(data)["loss_nll"].backward()
            return [w.grad.clone() for w in ens.weights]

        before = grads(td)
        changed = td.clone()
        changed["next", "observation"][2] += 5.0  # only member 2's rows
        after = grads(changed)
        for b, a in zip(before, after):
            assert torch.equal(a[[0, 1, 3]], b[[0, 1, 3]]) and not torch.equal(a[2], b[2])

    def test_shared_rows_are_scored_by_every_member(self):
        ens = make_ensemble()
        loss = EnsembleNLLLoss(ens)
        td = transitions(8)
        shared = loss(td)
        expanded = loss(td.expand(E, 8).clone())
        torch.testing.assert_close(shared["loss_nll"], expanded["loss_nll"])
        torch.testing.assert_close(shared["mse_per_member"], expanded["mse_per_member"])
        assert loss(transitions(E))["mse_per_member"].shape == (E,)  # [E] alone is a shared batch

    def test_gradient_routing(self):
        ens = make_ensemble()
        terms = loss_terms(EnsembleNLLLoss(ens), transitions(E, 8))
        ens.zero_grad()
        terms["loss_bounds"].backward(retain_graph=True)
        assert torch.allclose(ens.max_log_var.grad, torch.full((OBS + 1,), 0.01))
        assert torch.allclose(ens.min_log_var.grad, torch.full((OBS + 1,), -0.01))
        assert all(w.grad is None for w in ens.weights)
        ens.zero_grad(set_to_none=True)
        terms["loss_weight_decay"].backward(retain_graph=True)
        for c, w in zip((1e-3, 2e-3), ens.weights):
            torch.testing.assert_close(w.grad, c * w.detach())
        assert all(b.grad is None for b in ens.biases) and ens.max_log_var.grad is None
        ens.zero_grad(set_to_none=True)
        terms["loss_nll"].backward()
        for p in [*ens.weights, *ens.biases]:
            assert (p.grad.flatten(1).abs().sum(1) > 0).all()  # every member
        # the NLL reaches the learnable bounds through the soft clamp
        assert ens.max_log_var.grad is not None and ens.min_log_var.grad is not None

    def test_set_keys(self):
        loss = EnsembleNLLLoss(make_ensemble())
        loss.set_keys(observation="obs")
        td = transitions(E, 4).rename_key_("observation", "obs")
        assert loss(td)["loss_nll"].isfinite()
        assert loss.in_keys[0] == "obs"

    def test_bad_input(self):
        loss = EnsembleNLLLoss(make_ensemble())
        with pytest.raises(KeyError, match=r"EnsembleNLLLoss: missing key \('next', 'reward'\)"):
            loss(transitions(6).exclude(("next", "reward")))
        bad = transitions(6)
        bad["action"] = torch.randn(6, ACT + 1)
        with pytest.raises(ValueError, match=r"'action' must have shape \[\*batch, 2\]"):
            loss(bad)
        bad = transitions(6)
        bad["next", "observation"][0, 0] = float("nan")
        with pytest.raises(ValueError, match="non-finite"):
            loss(bad)
        with pytest.raises(TypeError, match="expects a GaussianEnsemble, got CVAE"):
            EnsembleNLLLoss(
                CVAE(OBS, ACT, encoder_cells=(4,), prior_cells=(4,), decoder_cells=(4,))
            )
