"""Behaviour shared by the four CVAE losses, and gradient routing per loss term."""

import pytest
import torch
from tests._helpers import grads_of, make_tiny_cvae, make_transitions
from tensordict import TensorDict

from torchrl_cvae import ELBOLoss, MMDLoss, PriorDistillationLoss, WorldModelNLLLoss


def mmd_batch(n_real=16, n_model=12):
    model = make_transitions((n_model,)).exclude("next")
    model["observation"] = model["observation"] + 1.0
    return TensorDict(real=make_transitions((n_real,)), model=model)


LOSSES = {
    ELBOLoss: (
        {"loss_reconstruction", "loss_kl", "loss_bounds"},
        {"kl", "nll", "elbo", "mse", "posterior_scale", "prior_scale"},
    ),
    PriorDistillationLoss: ({"loss_prior_kl"}, {"prior_kl"}),
    WorldModelNLLLoss: ({"loss_nll", "loss_bounds"}, {"nll", "mse"}),
    MMDLoss: ({"loss_mmd"}, {"mmd"}),
}


def batch_for(cls):
    return mmd_batch() if cls is MMDLoss else make_transitions((16,))


def routed(cvae):
    """Which of encoder / prior / decoder received gradient."""
    return {
        part: any(grads_of(getattr(cvae, part)).values())
        for part in ("encoder", "prior", "decoder")
    }


@pytest.mark.parametrize("cls", list(LOSSES))
class TestLossContract:
    def test_output_keys_scalar_finite_and_detached(self, cls):
        loss = cls(make_tiny_cvae())
        out = loss(batch_for(cls))
        losses, diagnostics = LOSSES[cls]
        assert set(out.keys()) == losses | diagnostics
        assert set(loss.out_keys) == losses | diagnostics
        for key in out.keys():
            assert out[key].shape == () and torch.isfinite(out[key])
        for key in diagnostics:
            assert not out[key].requires_grad
        for key in losses - {"loss_bounds"}:
            assert out[key].requires_grad

    def test_input_unchanged(self, cls):
        td = batch_for(cls)
        before = td.clone()
        cls(make_tiny_cvae())(td)
        assert set(td.keys(True, True)) == set(before.keys(True, True))
        assert (td == before).all()

    def test_every_trainable_part_gets_gradient(self, cls):
        cvae = make_tiny_cvae()
        out = cls(cvae)(batch_for(cls))
        sum(v for k, v in out.items() if k.startswith("loss_")).backward()
        expected = {
            ELBOLoss: dict(encoder=True, prior=True, decoder=True),
            PriorDistillationLoss: dict(encoder=False, prior=True, decoder=False),
            WorldModelNLLLoss: dict(encoder=False, prior=True, decoder=True),
            MMDLoss: dict(encoder=False, prior=True, decoder=False),
        }[cls]
        assert routed(cvae) == expected
        for part, trained in expected.items():
            if trained:  # every parameter of a trained part, not just some
                grads = grads_of(getattr(cvae, part))
                if cls is MMDLoss:  # mean features: the variance bounds play no part
                    grads = {k: v for k, v in grads.items() if "log_var" not in k}
                assert all(grads.values()), (part, grads)

    def test_set_keys(self, cls):
        loss = cls(make_tiny_cvae())
        loss.set_keys(observation=("obs", "state"))
        assert loss.tensor_keys.observation == ("obs", "state")
        with pytest.raises(ValueError):
            loss.set_keys(not_a_key="x")

    def test_missing_key_error(self, cls):
        td = batch_for(cls)
        target = td["real"] if cls is MMDLoss else td
        del target["action"]
        with pytest.raises(KeyError, match=r"missing key 'action'"):
            cls(make_tiny_cvae())(td)


def test_remapped_nested_keys_are_read():
    cvae = make_tiny_cvae()
    td = make_transitions((8,))
    remapped = TensorDict(
        obs=TensorDict(state=td["observation"], batch_size=[8]),
        act=td["action"],
        nxt=TensorDict(state=td["next", "observation"], rew=td["next", "reward"], batch_size=[8]),
        batch_size=[8],
    )
    loss = ELBOLoss(cvae)
    loss.set_keys(
        observation=("obs", "state"),
        action="act",
        next_observation=("nxt", "state"),
        reward=("nxt", "rew"),
    )
    torch.manual_seed(3)
    a = loss(remapped)
    torch.manual_seed(3)
    b = ELBOLoss(cvae)(td)
    torch.testing.assert_close(a["loss_reconstruction"], b["loss_reconstruction"])


class TestELBOLoss:
    def test_kl_term_routes_to_encoder_and_prior_only(self):
        cvae = make_tiny_cvae()
        ELBOLoss(cvae)(make_transitions((16,)))["loss_kl"].backward()
        assert routed(cvae) == dict(encoder=True, prior=True, decoder=False)

    def test_reconstruction_term_routes_to_encoder_and_decoder_only(self):
        cvae = make_tiny_cvae()
        ELBOLoss(cvae)(make_transitions((16,)))["loss_reconstruction"].backward()
        assert routed(cvae) == dict(encoder=True, prior=False, decoder=True)

    def test_samples_are_reparameterised_inside_the_loss(self):
        # The loss metaclass forces DETERMINISTIC exploration; the ELBO must still sample z.
        cvae = make_tiny_cvae()
        loss = ELBOLoss(cvae)
        td = make_transitions((16,))
        assert loss(td)["loss_reconstruction"] != loss(td)["loss_reconstruction"]

    def test_value_equals_hand_computation(self):
        from torchrl_cvae.objectives import gaussian_kl, gaussian_nll

        cvae = make_tiny_cvae()
        td = make_transitions((10,))
        torch.manual_seed(5)
        out = ELBOLoss(cvae, kl_coeff=0.5)(td)
        torch.manual_seed(5)
        full = cvae.prior(cvae(td.clone()))  # training path samples z with the same noise
        kl = gaussian_kl(
            full["posterior", "loc"],
            full["posterior", "scale"],
            full["prior", "loc"],
            full["prior", "scale"],
        )
        nll = gaussian_nll(full["cvae", "target"], full["decoder", "loc"], full["decoder", "scale"])
        torch.testing.assert_close(out["loss_kl"], 0.5 * kl.mean())
        torch.testing.assert_close(out["loss_reconstruction"], nll.mean())
        torch.testing.assert_close(out["elbo"], -(kl + nll).mean())

    def test_schedulable_kl_coeff(self):
        loss = ELBOLoss(make_tiny_cvae())
        buffer = loss.kl_coeff
        loss.kl_coeff = 0.0
        assert loss.kl_coeff is buffer and loss.kl_coeff.item() == 0.0
        assert loss(make_transitions((8,)))["loss_kl"].item() == 0.0

    def test_reduction_none_keeps_batch(self):
        out = ELBOLoss(make_tiny_cvae(), reduction="none")(make_transitions((2, 3)))
        assert out["loss_reconstruction"].shape == (2, 3)
        assert out["loss_kl"].shape == (2, 3)

    def test_num_samples_averages(self):
        cvae = make_tiny_cvae()
        td = make_transitions((32,))
        one = torch.stack([ELBOLoss(cvae)(td)["loss_reconstruction"] for _ in range(40)]).std()
        many = torch.stack(
            [ELBOLoss(cvae, num_samples=16)(td)["loss_reconstruction"] for _ in range(40)]
        ).std()
        assert many < one

    def test_bad_options(self):
        with pytest.raises(ValueError, match="num_samples"):
            ELBOLoss(make_tiny_cvae(), num_samples=0)
        with pytest.raises(ValueError, match="reduction"):
            ELBOLoss(make_tiny_cvae(), reduction="max")
        with pytest.raises(TypeError, match="expects a CVAE"):
            ELBOLoss(torch.nn.Linear(2, 2))

    def test_wrong_shape_error(self):
        td = make_transitions((8,))
        td["action"] = torch.randn(8, 5)
        with pytest.raises(
            ValueError, match=r"'action' must have shape \[\*batch, 2\], got \[8, 5\]"
        ):
            ELBOLoss(make_tiny_cvae())(td)

    def test_non_finite_error(self):
        td = make_transitions((8,))
        td["next", "reward"][3] = float("nan")
        with pytest.raises(ValueError, match=r"\('next', 'reward'\) holds 1 non-finite"):
            ELBOLoss(make_tiny_cvae())(td)


class TestPriorDistillationLoss:
    def test_zero_when_prior_equals_posterior(self):
        cvae = make_tiny_cvae()
        td = make_transitions((8,))
        post = cvae.encoder(cvae.target(cvae.condition(td.clone())))
        loss = PriorDistillationLoss(cvae)
        # a prior that returns the posterior's parameters exactly
        cvae.prior.module.forward = lambda cond: (
            post["posterior", "loc"],
            post["posterior", "scale"],
        )
        assert loss(td)["prior_kl"].item() == pytest.approx(0.0, abs=1e-6)


class TestWorldModelNLLLoss:
    def test_encoder_unused(self):
        cvae = make_tiny_cvae()
        cvae.encoder.module.forward = None  # would fail if called
        WorldModelNLLLoss(cvae)(make_transitions((8,)))["loss_nll"].backward()
        assert routed(cvae) == dict(encoder=False, prior=True, decoder=True)


class TestMMDLoss:
    def test_prior_and_encoder_update(self):
        cvae = make_tiny_cvae()
        MMDLoss(cvae, update="prior_and_encoder")(mmd_batch())["loss_mmd"].backward()
        assert routed(cvae) == dict(encoder=True, prior=True, decoder=False)

    def test_sample_features_are_random(self):
        loss = MMDLoss(make_tiny_cvae(), feature="sample")
        td = mmd_batch()
        assert loss(td)["mmd"] != loss(td)["mmd"]

    def test_different_batch_sizes(self):
        assert torch.isfinite(MMDLoss(make_tiny_cvae())(mmd_batch(32, 7))["loss_mmd"])

    def test_missing_sub_tensordict(self):
        with pytest.raises(KeyError, match="missing sub-tensordict 'model'"):
            MMDLoss(make_tiny_cvae())(TensorDict(real=make_transitions((4,))))

    def test_bad_options(self):
        with pytest.raises(ValueError, match="feature must be"):
            MMDLoss(make_tiny_cvae(), feature="max")
        with pytest.raises(ValueError, match="update must be"):
            MMDLoss(make_tiny_cvae(), update="decoder")
        with pytest.raises(ValueError, match="positive"):
            MMDLoss(make_tiny_cvae(), bandwidths=[1.0, -1.0])
