"""Tests of SACUpdater and FusedCriticSACLoss: parameter updates, soft targets, bootstrapping, the
fused critic path, agreement with stock SACLoss and a hand-written SAC step, the inductor options.
Guard, state dict, determinism and compile fallback are tested for both updaters in
test_guarded_update.py."""

from __future__ import annotations

import contextlib
import importlib.util
import math
import pathlib
import warnings

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate, ValueEstimators

from torchrl_cvae.modules import make_sac_actor, make_sac_qvalue
from torchrl_cvae.trainers import SACUpdater
from torchrl_cvae.trainers.compile_options import (
    SaveActivationsPartitioner,
    inductor_compile_kwargs,
)
from torchrl_cvae.trainers.sac_updater import FusedCriticSACLoss

OBS, ACT = 4, 2
BENCHMARK = pathlib.Path(__file__).parents[2] / "benchmarks" / "sac_update_throughput.py"


def make_updater(seed: int = 0, **kwargs) -> SACUpdater:
    torch.manual_seed(seed)
    spec = Bounded(-1.0, 1.0, shape=(ACT,))
    actor = make_sac_actor(OBS, spec, num_cells=(16, 16))
    return SACUpdater(
        actor, make_sac_qvalue(OBS, ACT, num_cells=(16, 16)), action_spec=spec, **kwargs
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


def snapshot(updater: SACUpdater) -> dict[str, torch.Tensor]:
    loss = updater.loss_module
    out = {
        f"actor.{k}": v.detach().clone()
        for k, v in loss.actor_network_params.flatten_keys(".").items()
    }
    out |= {
        f"q.{k}": v.detach().clone()
        for k, v in loss.qvalue_network_params.flatten_keys(".").items()
    }
    out |= {
        f"target.{k}": v.detach().clone()
        for k, v in loss.target_qvalue_network_params.flatten_keys(".").items()
    }
    out["log_alpha"] = loss.log_alpha.detach().clone()
    return out


def assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key, value in a.items():
        torch.testing.assert_close(value, b[key], rtol=0, atol=0, msg=key)


class TestSACUpdater:
    def test_update_changes_all_trained_params(self):
        updater = make_updater()
        before = snapshot(updater)
        metrics = updater.update(make_batch())
        after = snapshot(updater)
        assert set(metrics.keys()) == {
            "loss_actor",
            "loss_qvalue",
            "loss_alpha",
            "alpha",
            "entropy",
            "skipped",
        }
        assert all(v.shape == () for v in metrics.values()) and int(metrics["skipped"]) == 0
        for prefix in ("actor.", "q.", "target.", "log_alpha"):
            changed = [not torch.equal(before[k], after[k]) for k in before if k.startswith(prefix)]
            assert changed and all(changed), prefix

    def test_target_moves_by_tau(self):
        updater = make_updater(tau=0.1)
        before = snapshot(updater)
        updater.update(make_batch())
        after = snapshot(updater)
        for key in before:
            if key.startswith("target."):
                online = after["q." + key[len("target.") :]]
                expected = before[key] + 0.1 * (online - before[key])
                torch.testing.assert_close(after[key], expected, rtol=0, atol=1e-7)

    def test_truncation_bootstraps_termination_does_not(self):
        gamma, value = 0.9, 1.0
        updater = make_updater(gamma=gamma, alpha_init=1e-9)
        loss = updater.loss_module
        for params in (loss.qvalue_network_params, loss.target_qvalue_network_params):
            for key, p in params.items(True, True):
                p.data.zero_()
            params.get(("module", "4", "bias")).data.fill_(value)  # Q(s, a) == value everywhere
        terminated = torch.tensor([[True], [True], [False], [False]])
        truncated = ~terminated
        batch = make_batch(4, terminated=terminated, truncated=truncated)
        batch["next", "reward"].zero_()
        metrics = updater.update(batch)
        # targets: 0 for the terminated rows, gamma * value for the truncated ones; two critics
        expected = 2 * ((value - 0.0) ** 2 + (value - gamma * value) ** 2) / 2
        assert metrics["loss_qvalue"].item() == pytest.approx(expected, abs=1e-5)
        assert batch["td_error"].shape == (4,)

    def test_no_target_updater_warning(self):
        updater = make_updater()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            updater.update(make_batch())
        assert not [w for w in caught if "target" in str(w.message).lower()]

    def test_matches_hand_written_reference(self, monkeypatch):
        monkeypatch.syspath_prepend(str(BENCHMARK.parent))  # the benchmark imports _report
        spec = importlib.util.spec_from_file_location("sac_update_throughput", BENCHMARK)
        bench = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(bench)
        updater = make_updater(gamma=0.95, tau=0.01)
        hand = bench.hand_written_from(updater, gamma=0.95, tau=0.01)
        batch = make_batch(16, terminated=torch.rand(16, 1) < 0.3)
        torch.manual_seed(5)
        ours = updater.update(batch)
        torch.manual_seed(5)
        theirs = hand.update(batch)
        for key in ("loss_actor", "loss_qvalue", "loss_alpha", "alpha"):
            torch.testing.assert_close(ours[key], theirs[key], rtol=1e-5, atol=1e-6, msg=key)
        loss = updater.loss_module
        torch.testing.assert_close(loss.log_alpha.detach(), hand.log_alpha.detach())
        for i in range(2):
            ours_q = [
                loss.qvalue_network_params[i].flatten_keys(".")[f"module.{j}.weight"]
                for j in (0, 2, 4)
            ]
            theirs_q = [hand.critics[i][j].weight for j in (0, 2, 4)]
            for a, b in zip(ours_q, theirs_q):
                torch.testing.assert_close(a.detach(), b.detach(), rtol=1e-5, atol=1e-6)
            target = loss.target_qvalue_network_params[i].flatten_keys(".")["module.0.weight"]
            torch.testing.assert_close(target, hand.targets[i][0].weight, rtol=1e-5, atol=1e-6)
        assert math.isfinite(theirs["loss_actor"].item())

    def test_inductor_update_uses_the_activation_saving_partitioner(self, monkeypatch, request):
        # The partitioner is what makes the compiled update fast on CPU (no bool ReLU masks,
        # investigations/inductor_mask_store.py); caches off, so the graph is really partitioned.
        # config.patch, not monkeypatch.setattr: pytest's undo deletes a config entry it did not
        # find in the module __dict__, which breaks every later compilation in the process
        stack = contextlib.ExitStack()
        request.addfinalizer(stack.close)
        stack.enter_context(torch._inductor.config.patch(fx_graph_cache=False))
        stack.enter_context(torch._functorch.config.patch(enable_autograd_cache=False))
        calls = []
        original = SaveActivationsPartitioner.__call__

        def counting(self, gm, joint_inputs, **kwargs):
            calls.append(len(gm.graph.nodes))
            return original(self, gm, joint_inputs, **kwargs)

        monkeypatch.setattr(SaveActivationsPartitioner, "__call__", counting)
        torch._dynamo.reset()
        eager, compiled = make_updater(), make_updater(compile=True)
        for i in range(2):
            torch.manual_seed(i)
            a = eager.update(make_batch(seed=i))
            torch.manual_seed(i)
            b = compiled.update(make_batch(seed=i))
            torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)
        assert compiled.compiled and len(calls) == 1
        for x, y in zip(snapshot(eager).values(), snapshot(compiled).values()):
            torch.testing.assert_close(x, y, rtol=1e-4, atol=1e-5)


def count_calls(monkeypatch, owner, name: str) -> list:
    """Patch ``owner.name`` (a class attribute) to record its calls; returns the record."""
    calls = []
    original = getattr(owner, name)

    def counting(self, *args):
        calls.append(name)
        return original(self, *args)

    monkeypatch.setattr(owner, name, counting)
    return calls


def record_fallback_calls(loss: FusedCriticSACLoss) -> list:
    """Wrap the vmap evaluator SACLoss built; assigning goes through the property's setter."""
    calls = []
    fallback = loss.__dict__["_vmap_qnetworkN0_fallback"]

    def recording(*args):
        calls.append("vmap")
        return fallback(*args)

    loss._vmap_qnetworkN0 = recording
    return calls


class LayerNormCritic(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(OBS + ACT, 16), nn.LayerNorm(16), nn.ReLU(), nn.Linear(16, 1)
        )

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([observation, action], -1))


class TestFusedCriticSACLoss:
    def test_the_fused_critics_are_what_runs(self, monkeypatch):
        fused = count_calls(monkeypatch, FusedCriticSACLoss, "_fused_critics")
        updater = make_updater()
        loss = updater.loss_module
        vmap = record_fallback_calls(loss)
        assert loss.uses_fused_critics
        updater.update(make_batch())
        assert len(fused) == 3 and vmap == []  # actor loss, TD target, critic loss

    def test_set_vmap_randomness_cannot_undo_the_fused_path(self, monkeypatch):
        fused = count_calls(monkeypatch, FusedCriticSACLoss, "_fused_critics")
        updater = make_updater()
        loss = updater.loss_module
        loss.set_vmap_randomness("different")  # SACLoss rebuilds and assigns its vmap evaluator
        assert loss._vmap_qnetworkN0 == loss._fused_critics
        vmap = record_fallback_calls(loss)
        updater.update(make_batch())
        assert len(fused) == 3 and vmap == []

    def test_a_critic_that_is_not_a_plain_mlp_keeps_torchrls_vmap(self):
        torch.manual_seed(0)
        spec = Bounded(-1.0, 1.0, shape=(ACT,))
        qvalue = ValueOperator(LayerNormCritic(), in_keys=["observation", "action"])
        updater = SACUpdater(make_sac_actor(OBS, spec, num_cells=(16,)), qvalue, action_spec=spec)
        assert not updater.loss_module.uses_fused_critics
        vmap = record_fallback_calls(updater.loss_module)
        metrics = updater.update(make_batch())
        assert len(vmap) == 3 and int(metrics["skipped"]) == 0

    def test_same_losses_gradients_and_update_as_stock_sacloss(self):
        updater = make_updater(gamma=0.95)
        fused = updater.loss_module
        spec = Bounded(-1.0, 1.0, shape=(ACT,))
        stock = SACLoss(  # other initial parameters: the fused loss' state is loaded below
            make_sac_actor(OBS, spec, num_cells=(16, 16)),
            make_sac_qvalue(OBS, ACT, num_cells=(16, 16)),
            num_qvalue_nets=2,
            loss_function="l2",
            action_spec=spec,
            delay_qvalue=True,
        )
        stock.make_value_estimator(ValueEstimators.TD0, gamma=0.95)
        SoftUpdate(stock, tau=updater.tau)
        _ = stock.target_entropy  # materialise the lazy buffer, as SACUpdater does
        stock.load_state_dict(fused.state_dict())
        batch = make_batch(16, terminated=torch.rand(16, 1) < 0.3)
        outs, grads = [], []
        for loss in (fused, stock):
            torch.manual_seed(5)
            out = loss(batch.clone())
            (out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]).backward()
            outs.append(out.detach())
            grads.append(
                {k: p.grad.clone() for k, p in loss.named_parameters() if p.grad is not None}
            )
            loss.zero_grad(set_to_none=True)
        torch.testing.assert_close(outs[0], outs[1])
        assert grads[0].keys() == grads[1].keys() and len(grads[0]) > 0
        for key in grads[0]:
            torch.testing.assert_close(grads[0][key], grads[1][key], msg=key)
        # one full update: the same step as a stock SACLoss with Adam and SoftUpdate
        optim = torch.optim.Adam(
            [
                {"params": list(stock.actor_network_params.values(True, True))},
                {"params": list(stock.qvalue_network_params.values(True, True))},
                {"params": [stock.log_alpha]},
            ],
            lr=3e-4,
        )
        torch.manual_seed(6)
        updater.update(batch.clone())
        torch.manual_seed(6)
        out = stock(batch.clone())
        (out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]).backward()
        optim.step()
        with torch.no_grad():
            for p, t in zip(
                stock.qvalue_network_params.values(True, True),
                stock.target_qvalue_network_params.values(True, True),
            ):
                t.lerp_(p, updater.tau)
        theirs = stock.state_dict()
        for key, value in fused.state_dict().items():
            torch.testing.assert_close(value, theirs[key], rtol=1e-6, atol=1e-7, msg=key)


class TestInductorCompileKwargs:
    def test_adds_the_partitioner_for_inductor_only(self):
        options = inductor_compile_kwargs({"options": {"max_autotune": False}})
        assert isinstance(options["options"]["custom_partitioner_fn"], SaveActivationsPartitioner)
        assert options["options"]["max_autotune"] is False
        assert options["options"]["fallback_random"] is True
        assert inductor_compile_kwargs({"backend": "aot_eager"}) == {"backend": "aot_eager"}
        # torch.compile takes mode or options, not both: a mode is left alone
        assert inductor_compile_kwargs({"mode": "max-autotune"}) == {"mode": "max-autotune"}

    def test_keeps_the_callers_partitioner(self):
        given = {"options": {"custom_partitioner_fn": None, "fallback_random": False}}
        assert inductor_compile_kwargs(given) == given
        assert given == {"options": {"custom_partitioner_fn": None, "fallback_random": False}}


if __name__ == "__main__":
    pytest.main([__file__])
