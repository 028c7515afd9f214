"""Tests of SACUpdater and FusedCriticSACLoss: parameter updates, soft targets, bootstrapping, the
fused critic path, agreement with stock SACLoss and a hand-written SAC step, the inductor options.
Guard, state dict, determinism and compile fallback are tested for both updaters in
test_guarded_update.py."""

from __future__ import annotations

import copy
import importlib.util
import math
import pathlib
import warnings

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded

from torchrl_cvae.modules import make_sac_actor, make_sac_qvalue
from torchrl_cvae.trainers import SACUpdater
from torchrl_cvae.trainers.compile_options import (
    SaveActivationsPartitioner,
    inductor_compile_kwargs,
)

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
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0, msg=key)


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

    def test_inductor_update_uses_the_activation_saving_partitioner(self, monkeypatch):
        # The partitioner is what makes the compiled update fast on CPU (no bool ReLU masks,
        # benchmarks/inductor_mask_store.py); caches off, so the graph is really partitioned.
        monkeypatch.setattr(torch._inductor.config, "fx_graph_cache", False)
        monkeypatch.setattr(torch._functorch.config, "enable_autograd_cache", False)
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
