import pytest
import torch
from tensordict import TensorDict
from torch.nn import functional as F
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_cvae.modules import GaussianEnsemble
from torchrl_cvae.modules.gaussian_mlp import soft_clamp_log_var

OBS, ACT = 3, 2


def make_ensemble(**kwargs):
    config = dict(num_members=5, num_elites=3, num_cells=(16, 16), weight_decays=(1e-4, 2e-4, 3e-4))
    config.update(kwargs)
    return GaussianEnsemble(OBS, ACT, **config)


def inputs(*batch):
    return TensorDict(
        observation=torch.randn(*batch, OBS), action=torch.randn(*batch, ACT), batch_size=batch
    )


def label_members(ens):
    """Member e predicts Δs = r = e (fresh normalisers: standardised = real), tiny variance."""
    with torch.no_grad():
        ens.weights[-1].zero_()
        ens.biases[-1].zero_()
        ens.biases[-1][:, 0, : ens.target_dim] = torch.arange(ens.num_members)[:, None].float()
        ens.biases[-1][:, 0, ens.target_dim :] = -1e3  # log-variance at its lower bound


def reference_member(ens, e, condition):
    """Member e's forward written out with its own weights, one layer at a time."""
    x = condition
    for weight, bias in zip(ens.weights[:-1], ens.biases[:-1]):
        x = F.silu(x @ weight[e] + bias[e, 0])
    out = x @ ens.weights[-1][e] + ens.biases[-1][e, 0]
    loc, raw = out.chunk(2, dim=-1)
    return loc, soft_clamp_log_var(raw, ens.min_log_var, ens.max_log_var), x


class TestForward:
    @pytest.mark.parametrize("batch", [(), (4,), (2, 3)])
    def test_shapes_per_member(self, batch):
        ens = make_ensemble()
        loc, log_var = ens(torch.randn(*batch, OBS + ACT))
        assert loc.shape == log_var.shape == (5, *batch, OBS + 1)
        td = inputs(*batch)
        assert ens.features(td["observation"], td["action"]).shape == (5, *batch, 16)

    def test_per_member_rows(self):
        ens = make_ensemble()
        condition = torch.randn(5, 7, OBS + ACT)
        loc, _ = ens(condition)
        assert loc.shape == (5, 7, OBS + 1)
        changed = condition.clone()
        changed[1] += 1.0  # only member 1's rows
        loc2, _ = ens(changed)
        assert torch.equal(loc2[0], loc[0]) and not torch.allclose(loc2[1], loc[1])

    def test_batched_forward_equals_per_member_reference(self):
        ens = make_ensemble()
        with torch.no_grad():  # non-zero biases and bounds, so every term is exercised
            for bias in ens.biases:
                bias.normal_()
            ens.max_log_var.fill_(0.3)
            ens.min_log_var.fill_(-4.0)
        condition = torch.randn(9, OBS + ACT)
        loc, log_var = ens(condition)
        td = TensorDict(observation=condition[:, :OBS], action=condition[:, OBS:], batch_size=[9])
        features = ens.features(td["observation"], td["action"])  # fresh normaliser: identity
        for e in range(ens.num_members):
            ref_loc, ref_log_var, ref_features = reference_member(ens, e, condition)
            torch.testing.assert_close(loc[e], ref_loc)
            torch.testing.assert_close(log_var[e], ref_log_var)
            torch.testing.assert_close(features[e], ref_features)

    def test_log_variance_is_bounded_for_extreme_inputs(self):
        ens = make_ensemble()
        _, log_var = ens(torch.randn(100, OBS + ACT) * 1e4)
        assert torch.isfinite(log_var).all()
        assert (log_var >= -10.0 - 1e-4).all() and (log_var <= 0.5 + 1e-4).all()

    def test_normalisers(self):
        ens = make_ensemble()
        s, a = torch.randn(200, OBS) * 3 + 1, torch.randn(200, ACT)
        data = TensorDict(
            observation=s,
            action=a,
            next=TensorDict(observation=s + 2 * a[:, :1], reward=s[:, :1] * 5, batch_size=[200]),
            batch_size=[200],
        )
        ens.fit_normalizers(data)
        cond = ens.condition(s, a)
        target = ens.target(s, data["next", "observation"], data["next", "reward"])
        assert cond.mean(0).abs().max() < 1e-5 and target.mean(0).abs().max() < 1e-5
        assert torch.allclose(cond.std(0), torch.ones(OBS + ACT), atol=1e-4)

    def test_state_dict_lists_each_tensor_once(self):
        ens = make_ensemble()
        keys = list(ens.state_dict())
        assert "elites" in keys and len(keys) == len(set(keys))
        assert not any("step" in k for k in keys)
        other = make_ensemble()
        other.load_state_dict(ens.state_dict())
        assert torch.equal(other.weights[0], ens.weights[0])

    def test_init_is_truncated_normal(self):
        ens = make_ensemble(num_cells=(200,), weight_decays=(0.0, 0.0))
        w = ens.weights[0]
        std = 1.0 / (2.0 * (OBS + ACT) ** 0.5)
        assert w.abs().max() <= 2 * std + 1e-6 and abs(w.std().item() - 0.88 * std) < 0.1 * std
        assert all(torch.equal(b, torch.zeros_like(b)) for b in ens.biases)


class TestRegularisers:
    def test_bound_penalty_reaches_the_bounds(self):
        ens = make_ensemble()
        assert ens.bound_penalty().item() == pytest.approx((OBS + 1) * 10.5)
        ens.bound_penalty().backward()
        assert torch.equal(ens.max_log_var.grad, torch.ones(OBS + 1))
        assert torch.equal(ens.min_log_var.grad, -torch.ones(OBS + 1))
        assert all(w.grad is None for w in ens.weights)

    def test_weight_decay_per_layer(self):
        ens = make_ensemble()
        expected = sum(c * 0.5 * w.pow(2).sum() for c, w in zip((1e-4, 2e-4, 3e-4), ens.weights))
        loss = ens.weight_decay_loss()
        torch.testing.assert_close(loss, expected)
        loss.backward()
        for c, w in zip((1e-4, 2e-4, 3e-4), ens.weights):
            torch.testing.assert_close(w.grad, c * w.detach())
        assert all(b.grad is None for b in ens.biases) and ens.max_log_var.grad is None

    def test_mbpo_defaults(self):
        ens = GaussianEnsemble(OBS, ACT)
        assert (ens.num_members, ens.num_elites, ens.num_cells) == (7, 5, (200,) * 4)
        torch.testing.assert_close(
            ens.weight_decays, torch.tensor([2.5e-5, 5e-5, 7.5e-5, 7.5e-5, 1e-4])
        )
        assert ens.weights[0].shape == (7, OBS + ACT, 200)
        assert ens.weights[-1].shape == (7, 200, 2 * (OBS + 1))
        assert isinstance(ens.activation, torch.nn.SiLU)

    def test_fixed_bounds(self):
        ens = make_ensemble(learn_bounds=False)
        assert "max_log_var" not in dict(ens.named_parameters())


class TestStep:
    @pytest.mark.parametrize("batch", [(), (5,), (2, 3)])
    def test_shapes(self, batch):
        out = make_ensemble().step_module(inputs(*batch))
        assert out["prediction", "observation"].shape == (*batch, OBS)
        assert out["prediction", "reward"].shape == (*batch, 1)
        assert out["prediction", "target"].shape == (*batch, OBS + 1)
        assert out["prediction", "member"].shape == batch

    def test_empty_batch(self):
        for mode in ("sampled", "all"):
            out = make_ensemble(rollout_mode=mode).step_module(inputs(0))
            assert out["prediction", "observation"].shape == (0, OBS)

    @pytest.mark.parametrize("mode", ["sampled", "all"])
    def test_only_elites_are_drawn(self, mode):
        ens = make_ensemble(rollout_mode=mode)
        label_members(ens)
        ens.set_elites([1, 3, 4])
        td = inputs(600)
        for exploration in (ExplorationType.DETERMINISTIC, ExplorationType.RANDOM):
            with set_exploration_type(exploration):
                out = ens.step_module(td.clone())
            member = out["prediction", "member"]
            assert set(member.unique().tolist()) == {1, 3, 4}
            # the prediction is the drawn member's: Δs = r = member index
            delta = out["prediction", "observation"] - td["observation"]
            torch.testing.assert_close(
                delta, member[:, None].float().expand(-1, OBS), atol=0.1, rtol=0
            )
            torch.testing.assert_close(
                out["prediction", "reward"][:, 0], member.float(), atol=0.1, rtol=0
            )

    def test_members_are_drawn_uniformly(self):
        ens = make_ensemble()
        ens.set_elites([0, 2, 4])
        member = ens.step_module(inputs(30_000))["prediction", "member"]
        counts = torch.bincount(member, minlength=5)
        assert counts[1] == counts[3] == 0
        assert (counts[[0, 2, 4]] - 10_000).abs().max() < 400  # ~4.6 standard deviations

    def test_deterministic_step_is_the_drawn_members_mean(self):
        ens = make_ensemble()
        td = inputs(50)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            out = ens.step_module(td.clone())
        loc, _ = ens(ens.condition(td["observation"], td["action"]))
        member = out["prediction", "member"]
        torch.testing.assert_close(out["prediction", "target"], loc[member, torch.arange(50)])
        torch.testing.assert_close(
            out["prediction", "observation"],
            td["observation"] + loc[member, torch.arange(50), :OBS],
        )
        random = ens.step_module(td.clone())
        assert not torch.allclose(random["prediction", "target"], out["prediction", "target"])

    def test_sampled_and_all_members_modes_agree_for_one_draw(self):
        sampled = make_ensemble()
        full = make_ensemble(rollout_mode="all")
        full.load_state_dict(sampled.state_dict())
        td = inputs(2000)
        for exploration in (ExplorationType.DETERMINISTIC, ExplorationType.RANDOM):
            outs = []
            for ens in (sampled, full):
                torch.manual_seed(5)
                with set_exploration_type(exploration):
                    outs.append(ens.step_module(td.clone()))
            assert torch.equal(outs[0]["prediction", "member"], outs[1]["prediction", "member"])
            for key in (("prediction", "observation"), ("prediction", "reward")):
                torch.testing.assert_close(outs[0][key], outs[1][key], rtol=0, atol=1e-5)

    def test_sampled_and_all_members_modes_give_one_distribution(self):
        # Independent draws for one start state: same per-member mixture, so same moments.
        ens = make_ensemble()
        td = inputs(1).expand(40_000).clone()
        samples = {}
        for mode, seed in (("sampled", 1), ("all", 2)):
            ens.rollout_mode = mode
            torch.manual_seed(seed)
            samples[mode] = ens.step_module(td.clone())["prediction", "observation"]
        a, b = samples["sampled"], samples["all"]
        stderr = a.std(0) / 40_000**0.5
        assert ((a.mean(0) - b.mean(0)).abs() < 6 * stderr * 2**0.5).all()
        torch.testing.assert_close(a.std(0), b.std(0), rtol=0.05, atol=0)

    def test_same_seed_same_step(self):
        ens = make_ensemble()
        td = inputs(64)
        torch.manual_seed(3)
        a = ens.step_module(td.clone())
        torch.manual_seed(3)
        b = ens.step_module(td.clone())
        assert (a == b).all()


class TestErrors:
    def test_bad_constructor_arguments(self):
        with pytest.raises(ValueError, match="1 <= num_elites <= num_members"):
            GaussianEnsemble(OBS, ACT, num_members=3, num_elites=4)
        with pytest.raises(ValueError, match="pass 3 weight_decays"):
            GaussianEnsemble(OBS, ACT, num_cells=(8, 8))
        with pytest.raises(ValueError, match="one non-negative value per layer"):
            GaussianEnsemble(OBS, ACT, num_cells=(8,), weight_decays=(1e-4,))
        with pytest.raises(ValueError, match="must be below"):
            make_ensemble(min_log_var=1.0, max_log_var=0.0)
        with pytest.raises(ValueError, match="rollout_mode must be one of"):
            make_ensemble(rollout_mode="mean")
        with pytest.raises(ValueError, match="must be positive"):
            GaussianEnsemble(0, ACT)

    def test_bad_elites(self):
        ens = make_ensemble()
        for bad in ([0, 1], [0, 0, 1], [0, 1, 5], [-1, 0, 1]):
            with pytest.raises(ValueError, match="elites must be 3 distinct member indices"):
                ens.set_elites(bad)
        assert torch.equal(ens.elites, torch.arange(3))

    def test_wrong_condition_size(self):
        with pytest.raises(ValueError, match=r"\[\*batch, 5\], got \[4, 3\]"):
            make_ensemble()(torch.randn(4, 3))
