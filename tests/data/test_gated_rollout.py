"""Per-sample rollout gates (MACURA, M2AC), the gated rollout and the rollout phase."""

import math

import pytest
import torch
from tests._helpers import make_tiny_model_env
from tensordict import TensorDict

from torchrl_cvae.data import (
    TRANSITION_KEYS,
    M2ACGate,
    MACURAGate,
    ModelRollout,
    gated_rollout,
)
from torchrl_cvae.evaluation import uncertainty_signal

ALL = torch.ones(6, dtype=torch.bool)


class TestMACURAGate:
    def test_threshold_is_the_running_mean_of_first_step_bars(self):
        gate = MACURAGate(xi=2.0, zeta=100.0, history=2)  # ζ = 100: the batch maximum
        assert gate.threshold == float("inf")
        gate.keep(0, torch.tensor([1.0, 3.0]), ALL[:2])  # bar 6
        gate.keep(1, torch.tensor([50.0, 1.0]), ALL[:2])  # later steps add no bar
        assert gate.threshold == 6.0
        gate.keep(0, torch.tensor([1.0, 5.0]), ALL[:2])  # bar 10
        assert gate.threshold == 8.0
        kept = gate.keep(0, torch.tensor([1.0, 1.0]), ALL[:2])  # bar 2; the oldest (6) drops
        assert gate.threshold == 6.0 and kept.all()

    def test_keeps_only_live_branches_under_the_bar(self):
        gate = MACURAGate(xi=1.0, zeta=50.0)
        gate.keep(0, torch.arange(6.0), ALL)  # κ = 2.5
        alive = torch.tensor([True, False, True, True, True, True])
        kept = gate.keep(1, torch.tensor([0.0, 0.0, 2.0, 3.0, 9.0, 1.0]), alive)
        assert kept.tolist() == [True, False, True, False, False, True]

    def test_state_round_trip_and_bad_arguments(self):
        gate = MACURAGate(xi=1.0, zeta=90.0)
        gate.keep(0, torch.arange(10.0), torch.ones(10, dtype=torch.bool))
        other = MACURAGate(xi=1.0, zeta=90.0)
        other.load_state_dict(gate.state_dict())
        assert other.threshold == gate.threshold == pytest.approx(8.1)
        with pytest.raises(ValueError, match="xi must be > 0"):
            MACURAGate(xi=0.0, zeta=90.0)
        with pytest.raises(ValueError, match=r"zeta must be in \(0, 100\]"):
            MACURAGate(xi=1.0, zeta=0.0)


class TestM2ACGate:
    def test_shares(self):
        gate = M2ACGate(horizon=10)
        assert gate.share(0) == pytest.approx(10 / 22) and gate.share(9) == pytest.approx(1 / 22)
        assert M2ACGate(horizon=1).share(0) == 0.5
        gate.begin(1)  # each rollout sets its own H
        assert gate.share(0) == 0.5

    def test_keeps_the_most_certain_live_branches(self):
        alive = torch.tensor([True, True, True, True, False, False])
        kept = M2ACGate(horizon=1).keep(0, torch.tensor([4.0, 1.0, 3.0, 2.0, 0.0, 0.0]), alive)
        assert kept.tolist() == [False, True, False, True, False, False]
        with pytest.raises(ValueError, match="horizon must be >= 1"):
            M2ACGate(horizon=0)


def make_env(termination_fn=None):
    torch.manual_seed(0)
    return make_tiny_model_env(termination_fn)


def first_coordinate(observation, action):
    return observation[:, 0]


def test_m2ac_keeps_the_start_states_of_lowest_uncertainty():
    env, policy = make_env()
    start = TensorDict(observation=torch.randn(40, 3), batch_size=[40])
    out, kept = gated_rollout(env, policy, start, 1, M2ACGate(horizon=1), first_coordinate)
    assert out.shape == (20,) and set(out.keys(True, True)) == set(TRANSITION_KEYS)
    lowest = start["observation"][start["observation"][:, 0].argsort()[:20]]
    assert torch.equal(out["observation"].sort(0).values, lowest.sort(0).values)
    assert kept.tolist() == [0.5]


def test_a_wide_bar_keeps_every_step_and_a_narrow_one_none():
    env, policy = make_env()
    start = TensorDict(observation=torch.randn(16, 3), batch_size=[16])
    out, kept = gated_rollout(env, policy, start, 3, MACURAGate(1e9, 100.0), first_coordinate)
    assert out.shape == (48,) and kept.tolist() == [1.0, 1.0, 1.0]
    # branch-ordered chaining: each kept step starts where the branch's previous step ended
    torch.testing.assert_close(out["observation"][16:32], out["next", "observation"][:16])
    none, kept = gated_rollout(
        env, policy, start, 3, MACURAGate(1e-9, 1.0), lambda o, a: o[:, 0].abs() + 1.0
    )
    assert none.shape == (0,) and kept.tolist() == [0.0, 0.0, 0.0]
    assert set(none.keys(True, True)) == set(TRANSITION_KEYS)  # empty, but it extends a buffer


def test_terminated_branches_stop():
    env, policy = make_env(lambda o, a, n: n[..., :1] > 0.0)
    start = TensorDict(observation=torch.randn(64, 3), batch_size=[64])
    out, kept = gated_rollout(env, policy, start, 4, MACURAGate(1e9, 100.0), first_coordinate)
    ended = int(out[:64]["next", "terminated"].sum())
    assert 0 < ended < 64 and kept[1] == pytest.approx((64 - ended) / 64)
    assert out.shape[0] == round(kept.sum().item() * 64)


def test_a_gate_that_revives_branches_is_an_error():
    class Revive:
        def begin(self, horizon):
            pass

        def keep(self, step, uncertainty, alive):
            kept = torch.ones_like(alive)
            if step == 0:
                kept[: len(kept) // 2] = False  # stops half the branches ...
            return kept  # ... and brings them back at step 1

    env, policy = make_env()
    start = TensorDict(observation=torch.randn(4, 3), batch_size=[4])
    with pytest.raises(RuntimeError, match="Revive kept a branch that had stopped"):
        gated_rollout(env, policy, start, 2, Revive(), first_coordinate)


def test_when_every_branch_terminates_the_rollout_ends():
    env, policy = make_env(lambda o, a, n: torch.ones_like(n[..., :1], dtype=torch.bool))
    start = TensorDict(observation=torch.randn(4, 3), batch_size=[4])
    out, kept = gated_rollout(env, policy, start, 3, MACURAGate(1e9, 100.0), first_coordinate)
    assert out.shape == (4,) and kept.tolist() == [1.0, 0.0, 0.0]


def make_deterministic_env(termination_fn=None):
    """A world model with no randomness (s' = 0.9 s + sum(a), r = sum(s)) and a fixed policy."""
    from tensordict.nn import TensorDictModule
    from torch import nn

    class Linear(nn.Module):
        def __init__(self):
            super().__init__()
            self.step_module = TensorDictModule(
                lambda o, a: (0.9 * o + a.sum(-1, keepdim=True), o.sum(-1, keepdim=True)),
                in_keys=["observation", "action"],
                out_keys=[("prediction", "observation"), ("prediction", "reward")],
            )

    return make_tiny_model_env(termination_fn, world_model=Linear())


def test_in_chunks_the_gated_rollout_is_the_same():
    env, policy = make_deterministic_env(lambda o, a, n: n[..., 1:2] > 0.5)
    start = TensorDict(observation=torch.randn(50, 3), batch_size=[50])
    runs = [
        gated_rollout(env, policy, start, 4, M2ACGate(horizon=4), first_coordinate, chunk_size=c)
        for c in (None, 7)  # 7: steps of 50, 25, ... live branches in uneven pieces
    ]
    (whole, kept_whole), (chunked, kept_chunked) = runs
    assert whole["next", "terminated"].any() and whole.shape[0] > 2 * 7
    assert torch.equal(kept_whole, kept_chunked) and (whole == chunked).all()
    with pytest.raises(ValueError, match="chunk_size must be >= 1 or None, got 0"):
        gated_rollout(env, policy, start, 1, M2ACGate(horizon=1), first_coordinate, chunk_size=0)


def test_uncertainty_signal_of_the_world_model():
    env, policy = make_env()
    score = uncertainty_signal(env.world_model, "latent_spread", num_draws=3)
    start = TensorDict(observation=torch.randn(10, 3), batch_size=[10])
    out, kept = gated_rollout(env, policy, start, 2, M2ACGate(horizon=2), score)
    assert out.shape[0] == round(kept.sum().item() * 10) and kept[0] == pytest.approx(0.3)
    with pytest.raises(ValueError, match="no uncertainty signal 'gjs'; choose from"):
        uncertainty_signal(env.world_model, "gjs")


class TestModelRollout:
    def test_without_a_gate_it_is_mbpos_branched_rollout(self):
        env, policy = make_env()
        rollout = ModelRollout()
        start = TensorDict(observation=torch.randn(8, 3), batch_size=[8])
        fake, metrics = rollout(env, policy, start, 2)
        assert fake.shape == (16,) and metrics == {} and rollout.metric_keys == ()
        assert rollout.state_dict() == {}

    def test_gated_metrics_and_state(self):
        env, policy = make_env()
        gate = MACURAGate(xi=1.0, zeta=50.0)
        rollout = ModelRollout(gate, first_coordinate, max_horizon=3)
        start = TensorDict(observation=torch.randn(40, 3), batch_size=[40])
        fake, metrics = rollout(env, policy, start, 2)
        assert set(metrics) == set(rollout.metric_keys)
        assert metrics["rollout_kept_share"] == pytest.approx(fake.shape[0] / 80)
        assert metrics["rollout_mean_length"] == pytest.approx(fake.shape[0] / 40)
        assert metrics["rollout_threshold"] == gate.threshold
        assert metrics["rollout_kept_step1"] <= 0.6 and math.isnan(metrics["rollout_kept_step3"])
        restored = ModelRollout(MACURAGate(xi=1.0, zeta=50.0), first_coordinate, max_horizon=3)
        restored.load_state_dict(rollout.state_dict())
        assert restored.gate.threshold == gate.threshold
        with pytest.raises(ValueError, match="horizon 4 exceeds max_horizon=3"):
            rollout(env, policy, start, 4)
        with pytest.raises(ValueError, match="a gate needs an uncertainty_fn"):
            ModelRollout(gate)
