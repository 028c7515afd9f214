"""Tests of GuardedUpdater through both of its subclasses: non-finite guard, compile fallback,
state dict, determinism, and that the trainers import without torch inductor internals."""

from __future__ import annotations

import copy
import subprocess
import sys
import textwrap
import warnings

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded

from torchrl_cvae.modules import make_ddpg_actor, make_sac_actor, make_sac_qvalue
from torchrl_cvae.trainers import DDPGUpdater, GuardedUpdater, SACUpdater

OBS, ACT = 4, 2
ALGORITHMS = ("sac", "ddpg")


def make_updater(algorithm: str, seed: int = 0, **kwargs) -> GuardedUpdater:
    torch.manual_seed(seed)
    spec = Bounded(-1.0, 1.0, shape=(ACT,))
    qvalue = make_sac_qvalue(OBS, ACT, num_cells=(16, 16))
    if algorithm == "sac":
        return SACUpdater(
            make_sac_actor(OBS, spec, num_cells=(16, 16)), qvalue, action_spec=spec, **kwargs
        )
    return DDPGUpdater(
        make_ddpg_actor(OBS, spec, num_cells=(16, 16)), qvalue, action_spec=spec, **kwargs
    )


def make_batch(n: int = 8, seed: int = 1) -> TensorDict:
    gen = torch.Generator().manual_seed(seed)
    flags = torch.rand(n, 1, generator=gen) < 0.25
    return TensorDict(
        observation=torch.randn(n, OBS, generator=gen),
        action=torch.rand(n, ACT, generator=gen) * 2 - 1,
        next=TensorDict(
            observation=torch.randn(n, OBS, generator=gen),
            reward=torch.randn(n, 1, generator=gen),
            done=flags,
            terminated=flags.clone(),
            batch_size=[n],
        ),
        batch_size=[n],
    )


def snapshot(updater: GuardedUpdater) -> dict[str, torch.Tensor]:
    """Every tensor of the loss module (online and target parameters, buffers)."""
    return {k: v.detach().clone() for k, v in updater.loss_module.state_dict().items()}


def assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key, value in a.items():
        torch.testing.assert_close(value, b[key], rtol=0, atol=0, msg=key)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
class TestGuard:
    def test_nan_reward_is_skipped_counted_and_reset_by_a_finite_update(self, algorithm):
        updater = make_updater(algorithm)
        before = snapshot(updater)
        bad = make_batch()
        bad["next", "reward"][0] = float("nan")
        for count in (1, 2):
            metrics = updater.update(bad)
            assert int(metrics["skipped"]) == 1
            assert (updater.skipped_updates, updater.consecutive_skips) == (count, count)
        assert_same(before, snapshot(updater))  # no optimiser step, no target update
        assert updater.optimizer.state_dict()["state"] == {}
        assert all(p.grad is None for p in updater.loss_module.parameters())
        assert int(updater.update(make_batch())["skipped"]) == 0
        assert (updater.skipped_updates, updater.consecutive_skips) == (2, 0)
        after = snapshot(updater)
        assert any(not torch.equal(before[k], after[k]) for k in before if k.startswith("target"))

    def test_infinite_gradient_with_a_finite_loss_is_skipped(self, algorithm):
        updater = make_updater(algorithm)
        weight = updater.optimizer.param_groups[1]["params"][0]  # a critic weight, both algorithms
        weight.register_hook(lambda grad: grad * float("inf"))
        before = snapshot(updater)
        metrics = updater.update(make_batch())
        assert int(metrics["skipped"]) == 1
        assert all(torch.isfinite(v) for k, v in metrics.items() if k.startswith("loss"))
        assert_same(before, snapshot(updater))
        assert updater.consecutive_skips == 1

    def test_returns_its_metric_keys_and_skipped(self, algorithm):
        updater = make_updater(algorithm)
        metrics = updater.update(make_batch())
        assert set(metrics.keys()) == {*updater.metric_keys, "skipped"}
        assert all(v.shape == () and torch.isfinite(v) for v in metrics.values())

    def test_rejects_a_tau_outside_0_1(self, algorithm):
        with pytest.raises(ValueError, match="tau"):
            make_updater(algorithm, tau=0.0)
        with pytest.raises(ValueError, match="tau"):
            make_updater(algorithm, tau=1.5)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
class TestStateAndDeterminism:
    def test_state_dict_round_trip_gives_identical_next_updates(self, algorithm):
        source = make_updater(algorithm, seed=0)
        for i in range(2):
            source.update(make_batch(seed=i))
        bad = make_batch(seed=9)
        bad["next", "reward"][:] = float("nan")
        source.update(bad)
        restored = make_updater(algorithm, seed=5)
        restored.load_state_dict(copy.deepcopy(source.state_dict()))
        assert (restored.skipped_updates, restored.consecutive_skips) == (1, 1)
        assert_same(snapshot(source), snapshot(restored))
        outputs = []
        for updater in (source, restored):
            torch.manual_seed(7)
            outputs.append([updater.update(make_batch(seed=20 + i)) for i in range(3)])
        assert_same(snapshot(source), snapshot(restored))
        for a, b in zip(*outputs):
            torch.testing.assert_close(a, b, rtol=0, atol=0)

    def test_same_seed_same_parameters(self, algorithm):
        results = []
        for _ in range(2):
            updater = make_updater(algorithm, seed=3)
            torch.manual_seed(11)
            for i in range(3):
                updater.update(make_batch(seed=i))
            results.append(snapshot(updater))
        assert_same(*results)
        other = snapshot(make_updater(algorithm, seed=4))
        assert any(not torch.equal(other[k], results[0][k]) for k in other)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
class TestCompile:
    def test_compiled_update_matches_eager(self, algorithm):
        eager, compiled = (
            make_updater(algorithm),
            make_updater(algorithm, compile={"backend": "eager"}),
        )
        for i in range(2):
            torch.manual_seed(i)
            a = eager.update(make_batch(seed=i))
            torch.manual_seed(i)
            b = compiled.update(make_batch(seed=i))
            torch.testing.assert_close(a, b)
        assert compiled.compiled
        bad = make_batch()
        bad["next", "reward"][0] = float("nan")
        assert int(compiled.update(bad)["skipped"]) == 1 and compiled.skipped_updates == 1

    def test_failed_compilation_warns_once_with_the_root_cause_and_runs_eagerly(self, algorithm):
        def broken_backend(gm, example_inputs):
            raise RuntimeError("no C++ compiler here")

        torch._dynamo.reset()
        eager = make_updater(algorithm)
        compiled = make_updater(algorithm, compile={"backend": broken_backend})
        assert compiled.compiled
        torch.manual_seed(0)
        a = eager.update(make_batch())
        torch.manual_seed(0)
        name = algorithm.upper()
        with pytest.warns(
            RuntimeWarning, match=f"{name} loss failed.*no C\\+\\+ compiler here.*run eagerly"
        ):
            b = compiled.update(make_batch())
        torch.testing.assert_close(a, b)
        assert not compiled.compiled
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # warned once, not on every update
            compiled.update(make_batch(seed=2))

    def test_a_bad_batch_raises_eagers_error_without_the_fallback_warning(self, algorithm):
        compiled = make_updater(algorithm, compile={"backend": "eager"})
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            with pytest.raises(KeyError, match="action"):
                compiled.update(make_batch().exclude("action"))
            # passes the in-key narrowing, fails inside the (compiled) loss: eager's error
            wrong = make_batch()
            wrong["observation"] = torch.randn(8, OBS + 1)
            with pytest.raises(RuntimeError, match="cannot be multiplied"):
                compiled.update(wrong)
        assert compiled.compiled


def test_trainers_import_and_update_without_inductor_internals():
    # tensordict and torchrl import parts of torch._inductor themselves; compile_options must
    # not need any more of it (nor torch._functorch.partitioners) unless an updater compiles.
    # Blocking the modules it needs makes any eager import of them fail.
    code = textwrap.dedent(
        """
        import sys
        import tensordict, torchrl, torchrl.objectives
        before = {m for m in sys.modules if m.startswith("torch._inductor")}
        for name in ("torch._inductor.custom_graph_pass", "torch._functorch.partitioners"):
            sys.modules[name] = None  # importing it now raises ImportError
        import torch
        from torchrl.data import Bounded
        import torchrl_cvae.trainers
        from torchrl_cvae.modules import make_ddpg_actor, make_sac_actor, make_sac_qvalue
        from torchrl_cvae.trainers import DDPGUpdater, SACUpdater
        from tensordict import TensorDict
        spec = Bounded(-1.0, 1.0, shape=(1,))
        flags = torch.zeros(4, 1, dtype=torch.bool)
        batch = TensorDict(observation=torch.randn(4, 3), action=torch.rand(4, 1),
            next=TensorDict(observation=torch.randn(4, 3), reward=torch.randn(4, 1),
                            done=flags, terminated=flags, batch_size=[4]), batch_size=[4])
        for cls, make_actor in ((SACUpdater, make_sac_actor), (DDPGUpdater, make_ddpg_actor)):
            actor = make_actor(3, spec, num_cells=(8,))
            updater = cls(actor, make_sac_qvalue(3, 1, num_cells=(8,)), action_spec=spec)
            assert int(updater.update(batch.clone())["skipped"]) == 0
        new = sorted(m for m in sys.modules if m.startswith("torch._inductor") and m not in before)
        assert not new, new
        print("ok")
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.strip().endswith("ok")


def test_a_subclass_must_name_its_losses():
    class NoLosses(GuardedUpdater):
        pass

    updater = make_updater("ddpg")
    with pytest.raises(TypeError, match="loss_keys"):
        NoLosses(updater.loss_module, updater.optimizer, online=[], target=[], tau=0.1)
    with pytest.raises(ValueError, match="matching shapes"):
        GuardedUpdater.__init__(
            updater,
            updater.loss_module,
            updater.optimizer,
            online=[torch.zeros(2)],
            target=[torch.zeros(3)],
            tau=0.1,
        )


if __name__ == "__main__":
    pytest.main([__file__])
