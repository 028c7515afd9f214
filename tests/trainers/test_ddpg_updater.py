"""Tests of DDPGUpdater: what it trains, soft targets of actor and critic, the TD(0) target,
agreement with a hand-written DDPG step, compilation. Guard, state dict and compile fallback are
tested for both updaters in test_guarded_update.py."""

from __future__ import annotations

import importlib.util
import pathlib
import warnings

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded

from torchrl_cvae.modules import make_ddpg_actor, make_sac_qvalue
from torchrl_cvae.trainers import DDPGUpdater

OBS, ACT = 4, 2
BENCHMARK = pathlib.Path(__file__).parents[2] / "benchmarks" / "ddpg_update_throughput.py"


def make_updater(seed: int = 0, cells=(16, 16), **kwargs) -> DDPGUpdater:
    torch.manual_seed(seed)
    spec = Bounded(-1.0, 1.0, shape=(ACT,))
    return DDPGUpdater(
        make_ddpg_actor(OBS, spec, num_cells=cells),
        make_sac_qvalue(OBS, ACT, num_cells=cells),
        action_spec=spec,
        **kwargs,
    )


def make_batch(n: int = 8, seed: int = 1, terminated=None, truncated=None) -> TensorDict:
    gen = torch.Generator().manual_seed(seed)
    terminated = torch.zeros(n, 1, dtype=torch.bool) if terminated is None else terminated
    truncated = torch.zeros(n, 1, dtype=torch.bool) if truncated is None else truncated
    return TensorDict(
        observation=torch.randn(n, OBS, generator=gen),
        action=torch.rand(n, ACT, generator=gen) * 2 - 1,
        next=TensorDict(
            observation=torch.randn(n, OBS, generator=gen),
            reward=torch.randn(n, 1, generator=gen),
            done=terminated | truncated,
            terminated=terminated,
            truncated=truncated,
            batch_size=[n],
        ),
        batch_size=[n],
    )


def trained(updater: DDPGUpdater) -> dict[str, torch.Tensor]:
    """Online and target parameters (not the TanhModule bounds), by name."""
    loss = updater.loss_module
    out = {}
    for name in ("actor_network", "value_network", "target_actor_network", "target_value_network"):
        params = getattr(loss, f"{name}_params")
        online = getattr(loss, f"{name.removeprefix('target_')}_params")
        for key, value in params.flatten_keys(".").items():
            if online.flatten_keys(".")[key].requires_grad:
                out[f"{name}.{key}"] = value.detach().clone()
    return out


def mlp(params: TensorDict, prefix: tuple[str, ...], x: torch.Tensor) -> torch.Tensor:
    """A one-hidden-layer ReLU MLP by hand (layers 0 and 2 of an MLP)."""
    hidden = torch.relu(x @ params[(*prefix, "0", "weight")].T + params[(*prefix, "0", "bias")])
    return hidden @ params[(*prefix, "2", "weight")].T + params[(*prefix, "2", "bias")]


class TestDDPGUpdater:
    def test_update_changes_actor_critic_and_both_targets(self):
        updater = make_updater()
        before = trained(updater)
        metrics = updater.update(make_batch())
        after = trained(updater)
        assert set(metrics.keys()) == {
            "loss_actor",
            "loss_value",
            "pred_value_max",
            "pred_value_mean",
            "target_value_max",
            "target_value_mean",
            "skipped",
        }
        assert all(v.shape == () for v in metrics.values()) and int(metrics["skipped"]) == 0
        for prefix in ("actor_network.", "value_network.", "target_actor_", "target_value_"):
            changed = [not torch.equal(before[k], after[k]) for k in before if k.startswith(prefix)]
            assert changed and all(changed), prefix

    def test_both_targets_move_by_exactly_tau(self):
        updater = make_updater(tau=0.1)
        before = trained(updater)
        updater.update(make_batch())
        after = trained(updater)
        targets = [k for k in before if k.startswith("target_")]
        assert {k.split(".")[0] for k in targets} == {
            "target_actor_network",
            "target_value_network",
        }
        for key in targets:
            online = after[key.removeprefix("target_")]
            expected = before[key] + 0.1 * (online - before[key])
            torch.testing.assert_close(after[key], expected, rtol=0, atol=1e-7, msg=key)

    def test_td_target_bootstraps_through_truncation_but_not_termination(self):
        gamma = 0.9
        updater = make_updater(cells=(8,), gamma=gamma)
        loss = updater.loss_module
        terminated = torch.tensor([[True], [False], [False], [True]])
        truncated = torch.tensor([[False], [True], [False], [False]])
        batch = make_batch(4, terminated=terminated, truncated=truncated)
        with torch.no_grad():  # by hand, from the pre-update parameters
            next_obs = batch["next", "observation"]
            next_action = torch.tanh(
                mlp(loss.target_actor_network_params, ("module", "0", "module"), next_obs)
            )
            next_q = mlp(
                loss.target_value_network_params,
                ("module",),
                torch.cat([next_obs, next_action], -1),
            )
            reward = batch["next", "reward"]
            target = (reward + gamma * (~terminated).float() * next_q).squeeze(-1)
            q = mlp(
                loss.value_network_params,
                ("module",),
                torch.cat([batch["observation"], batch["action"]], -1),
            )
            expected_td_error = (q.squeeze(-1) - target) ** 2
        assert not torch.allclose(target[1], reward[1, 0])  # the truncated row bootstraps
        torch.testing.assert_close(target[[0, 3]], reward[[0, 3], 0])  # terminated rows do not
        metrics = updater.update(batch)
        torch.testing.assert_close(batch["td_error"], expected_td_error)
        torch.testing.assert_close(metrics["loss_value"], expected_td_error.mean())
        torch.testing.assert_close(metrics["target_value_mean"], target.mean())

    def test_matches_hand_written_reference(self, monkeypatch):
        monkeypatch.syspath_prepend(str(BENCHMARK.parent))  # the benchmark imports its helpers
        spec = importlib.util.spec_from_file_location("ddpg_update_throughput", BENCHMARK)
        bench = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(bench)
        updater = make_updater(gamma=0.95, tau=0.01)
        hand = bench.hand_written_from(updater, gamma=0.95, tau=0.01)
        for i in range(3):
            batch = make_batch(16, seed=i, terminated=torch.rand(16, 1) < 0.3)
            ours, theirs = updater.update(batch.clone()), hand.update(batch.clone())
            for key in ("loss_actor", "loss_value"):
                torch.testing.assert_close(ours[key], theirs[key], msg=key)
        loss = updater.loss_module
        pairs = (
            (loss.actor_network_params, ("module", "0", "module"), hand.policy),
            (loss.target_actor_network_params, ("module", "0", "module"), hand.target_policy),
            (loss.value_network_params, ("module",), hand.critic),
            (loss.target_value_network_params, ("module",), hand.target_critic),
        )
        for params, prefix, net in pairs:
            for j in (0, 2, 4):
                torch.testing.assert_close(
                    params[(*prefix, str(j), "weight")].detach(), net[j].weight.detach()
                )

    def test_defaults_follow_the_retuned_ddpg(self):
        updater = make_updater()
        assert [g["lr"] for g in updater.optimizer.param_groups] == [3e-4, 3e-4]
        assert all(g["fused"] for g in updater.optimizer.param_groups)
        assert updater.tau == 0.005
        assert updater.loss_module.value_estimator.gamma.item() == pytest.approx(0.99)
        assert updater.loss_module.delay_actor and updater.loss_module.delay_value

    def test_no_target_updater_warning(self):
        updater = make_updater()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            updater.update(make_batch())
        assert not [w for w in caught if "target" in str(w.message).lower()]

    def test_rejects_bad_arguments(self):
        with pytest.raises(ValueError, match="loss_function"):
            make_updater(loss_function="huber")
        spec = Bounded(-1.0, 1.0, shape=(1, ACT))
        with pytest.raises(ValueError, match="action_spec"):
            DDPGUpdater(
                make_ddpg_actor(OBS, Bounded(-1.0, 1.0, shape=(ACT,)), num_cells=(8,)),
                make_sac_qvalue(OBS, ACT, num_cells=(8,)),
                action_spec=spec,
            )

    def test_inductor_update_matches_eager(self):
        torch._dynamo.reset()
        eager, compiled = make_updater(), make_updater(compile=True)
        for i in range(2):
            a = eager.update(make_batch(seed=i))
            b = compiled.update(make_batch(seed=i))
            torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)
        assert compiled.compiled
        for key, value in trained(eager).items():
            torch.testing.assert_close(value, trained(compiled)[key], rtol=1e-4, atol=1e-5)


if __name__ == "__main__":
    pytest.main([__file__])
