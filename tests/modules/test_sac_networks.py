"""Tests of the actor and critic builders (SAC, DDPG) and of the DDPG exploration policy."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_cvae.modules import (
    make_ddpg_actor,
    make_ddpg_exploration_policy,
    make_sac_actor,
    make_sac_qvalue,
    sac_networks,
)


def _obs(batch, dim=5):
    return TensorDict(observation=torch.randn(*batch, dim), batch_size=batch)


class TestMakeSACActor:
    @pytest.mark.parametrize("batch", [(), (4,), (2, 3)])
    def test_keys_and_shapes(self, batch):
        actor = make_sac_actor(5, Bounded(-1.0, 1.0, shape=(3,)), num_cells=(16, 16))
        td = actor(_obs(batch))
        for key in ("loc", "scale", "action"):
            assert td[key].shape == (*batch, 3)
        assert (td["scale"] > 0).all()

    def test_actions_within_bounds(self):
        low, high = torch.tensor([-2.0, 0.0, 1.0]), torch.tensor([2.0, 0.5, 3.0])
        actor = make_sac_actor(5, Bounded(low, high, shape=(3,)), num_cells=(16,))
        # large inputs push tanh into saturation, the worst case for the bounds
        td = actor(TensorDict(observation=100 * torch.randn(512, 5), batch_size=[512]))
        assert ((td["action"] >= low) & (td["action"] <= high)).all()
        assert td["action"].std(0).min() > 0  # and it is not collapsed onto one value

    def test_deterministic_mode(self):
        actor = make_sac_actor(5, Bounded(-1.0, 1.0, shape=(3,)), num_cells=(16,))
        td = _obs((6,))
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            first, second = actor(td.clone())["action"], actor(td.clone())["action"]
            loc = actor(td.clone())["loc"]
        torch.testing.assert_close(first, second)
        torch.testing.assert_close(first, torch.tanh(loc))
        random_a, random_b = actor(td.clone())["action"], actor(td.clone())["action"]
        assert not torch.allclose(random_a, random_b)

    def test_no_lazy_layers_and_sizes(self):
        actor = make_sac_actor(
            7, Bounded(-1.0, 1.0, shape=(2,)), num_cells=(32, 8), activation_class=nn.Tanh
        )
        linears = [m for m in actor.modules() if isinstance(m, nn.Linear)]
        assert [(m.in_features, m.out_features) for m in linears] == [(7, 32), (32, 8), (8, 4)]
        assert any(isinstance(m, nn.Tanh) for m in actor.modules())

    def test_rejects_bad_sizes(self):
        with pytest.raises(ValueError, match="observation_dim"):
            make_sac_actor(0, Bounded(-1.0, 1.0, shape=(2,)))


class TestMakeSACQValue:
    @pytest.mark.parametrize("batch", [(), (4,), (2, 3)])
    def test_keys_and_shapes(self, batch):
        qvalue = make_sac_qvalue(5, 3, num_cells=(16, 16))
        td = _obs(batch)
        td["action"] = torch.rand(*batch, 3)
        assert qvalue(td)["state_action_value"].shape == (*batch, 1)
        assert qvalue.in_keys == ["observation", "action"]

    def test_reads_both_inputs(self):
        qvalue = make_sac_qvalue(5, 3, num_cells=(16,))
        td = TensorDict(observation=torch.randn(4, 5), action=torch.rand(4, 3), batch_size=[4])
        base = qvalue(td.clone())["state_action_value"]
        other_action = td.clone().set("action", torch.rand(4, 3))
        other_obs = td.clone().set("observation", torch.randn(4, 5))
        assert not torch.allclose(base, qvalue(other_action)["state_action_value"])
        assert not torch.allclose(base, qvalue(other_obs)["state_action_value"])

    def test_sizes(self):
        qvalue = make_sac_qvalue(7, 2, num_cells=(32,))
        linears = [m for m in qvalue.modules() if isinstance(m, nn.Linear)]
        assert [(m.in_features, m.out_features) for m in linears] == [(9, 32), (32, 1)]


LOW, HIGH = torch.tensor([-2.0, 0.0]), torch.tensor([2.0, 0.5])  # scales 2 and 0.25


def centred_ddpg_actor() -> tuple[TensorDictModule, Bounded]:
    """A DDPG actor whose action is the middle of the bounds for every observation."""
    spec = Bounded(LOW, HIGH, shape=(2,))
    actor = make_ddpg_actor(5, spec, num_cells=(8,))
    last = [m for m in actor.modules() if isinstance(m, nn.Linear)][-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.zero_()  # tanh(0) = 0: the middle of [low, high]
    return actor, spec


class TestMakeDDPGActor:
    @pytest.mark.parametrize("batch", [(), (4,), (2, 3)])
    def test_writes_only_the_action(self, batch):
        actor = make_ddpg_actor(5, Bounded(-1.0, 1.0, shape=(3,)), num_cells=(16, 16))
        td = actor(_obs(batch))
        assert set(td.keys()) == {"observation", "action"}
        assert td["action"].shape == (*batch, 3)
        assert actor.out_keys == ["action"] and actor.in_keys == ["observation"]

    def test_actions_within_bounds_and_deterministic(self):
        actor = make_ddpg_actor(5, Bounded(LOW, HIGH, shape=(2,)), num_cells=(16,))
        td = TensorDict(observation=100 * torch.randn(512, 5), batch_size=[512])
        first, second = actor(td.clone())["action"], actor(td.clone())["action"]
        assert ((first >= LOW) & (first <= HIGH)).all()
        torch.testing.assert_close(first, second, rtol=0, atol=0)  # no noise in the actor

    def test_sizes(self):
        actor = make_ddpg_actor(7, Bounded(-1.0, 1.0, shape=(2,)), num_cells=(32, 8))
        linears = [m for m in actor.modules() if isinstance(m, nn.Linear)]
        assert [(m.in_features, m.out_features) for m in linears] == [(7, 32), (32, 8), (8, 2)]

    def test_rejects_bad_sizes(self):
        with pytest.raises(ValueError, match="observation_dim"):
            make_ddpg_actor(0, Bounded(-1.0, 1.0, shape=(2,)))
        with pytest.raises(ValueError, match="action_spec"):
            make_ddpg_actor(3, Bounded(-1.0, 1.0, shape=(1, 2)))


class TestDDPGExplorationPolicy:
    def test_noise_has_the_scale_of_each_action_dimension(self):
        actor, spec = centred_ddpg_actor()
        policy = make_ddpg_exploration_policy(actor, spec, sigma=0.1)
        td = TensorDict(observation=torch.randn(20000, 5), batch_size=[20000])
        noise = policy(td.clone())["action"] - actor(td.clone())["action"]
        expected = 0.1 * (HIGH - LOW) / 2
        torch.testing.assert_close(noise.std(0), expected, rtol=0.03, atol=0)
        torch.testing.assert_close(noise.mean(0), torch.zeros(2), rtol=0, atol=0.01)

    def test_stays_within_the_bounds(self):
        actor, spec = centred_ddpg_actor()
        policy = make_ddpg_exploration_policy(actor, spec, sigma=3.0)  # clipped often
        action = policy(TensorDict(observation=torch.randn(4096, 5), batch_size=[4096]))["action"]
        assert ((action >= LOW) & (action <= HIGH)).all()
        assert (action == LOW).any(0).all() and (action == HIGH).any(0).all()

    def test_no_noise_in_deterministic_mode(self):
        actor, spec = centred_ddpg_actor()
        policy = make_ddpg_exploration_policy(actor, spec, sigma=0.5)
        td = _obs((64,))
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            torch.testing.assert_close(policy(td.clone())["action"], actor(td.clone())["action"])
        assert not torch.allclose(policy(td.clone())["action"], actor(td.clone())["action"])

    def test_shares_the_actor_and_anneals_sigma(self):
        actor, spec = centred_ddpg_actor()
        policy = make_ddpg_exploration_policy(
            actor, spec, sigma=0.5, sigma_end=0.1, annealing_num_steps=4
        )
        assert policy[0] is actor
        policy[-1].step(2)
        assert policy[-1].sigma.item() == pytest.approx(0.3)
        policy[-1].step(10)
        assert policy[-1].sigma.item() == pytest.approx(0.1)
        with pytest.raises(ValueError, match="sigma"):
            make_ddpg_exploration_policy(actor, spec, sigma=0.1, sigma_end=0.2)


def test_sac_networks_keeps_its_builders():
    assert sac_networks.make_sac_actor is make_sac_actor
    assert sac_networks.make_sac_qvalue is make_sac_qvalue


if __name__ == "__main__":
    pytest.main([__file__])
