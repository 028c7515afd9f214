"""Tests of the SAC actor and critic builders."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_cvae.modules import make_sac_actor, make_sac_qvalue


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


if __name__ == "__main__":
    pytest.main([__file__])
