"""Tests of StackedSACUpdater: per seed the numbers of its own SACUpdater, gradient isolation,
inactive and non-finite seeds frozen, bf16, state dicts in SACUpdater's format, errors.

Tolerance. The stacked critics and actors run as ``baddbmm`` over a seed dim where SACUpdater
uses ``addmm`` (and its own fused critics), so float32 sums may be reordered: parameters and
optimiser moments are compared with ``atol=1e-5, rtol=1e-4`` after several updates (measured
differences are ~1e-7), step counts and skip counters exactly.
"""

from __future__ import annotations

import contextlib

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.data import Bounded

from torchrl_cvae.modules import make_sac_actor, make_sac_qvalue
from torchrl_cvae.trainers import SACUpdater, StackedSACUpdater
from torchrl_cvae.trainers.stacked_adam import StackedAdam
from torchrl_cvae.trainers.stacked_checks import drop_loss_cache
from torchrl_cvae.utils import autocast

OBS, ACT, B = 5, 2, 16
TOL = {"atol": 1e-5, "rtol": 1e-4}
# asymmetric bounds: the distribution's tanh is followed by an affine map
SPEC = Bounded(torch.tensor([-1.0, -2.0]), torch.tensor([1.0, 3.0]), shape=(ACT,))


def make_updater(seed: int, cells=(16, 16), **kwargs) -> SACUpdater:
    torch.manual_seed(seed)
    return SACUpdater(
        make_sac_actor(OBS, SPEC, num_cells=cells),
        make_sac_qvalue(OBS, ACT, num_cells=cells),
        action_spec=SPEC,
        **kwargs,
    )


def make_batch(gen: torch.Generator, nan: bool = False) -> TensorDict:
    flags = torch.rand(B, 1, generator=gen) < 0.2
    reward = torch.randn(B, 1, generator=gen)
    if nan:
        reward[0] = float("nan")
    return TensorDict(
        observation=torch.randn(B, OBS, generator=gen),
        action=torch.rand(B, ACT, generator=gen) * 2 - 1,
        next=TensorDict(observation=torch.randn(B, OBS, generator=gen), reward=reward,
                        done=flags, terminated=flags.clone(), batch_size=[B]),
        batch_size=[B],
    )


def data(steps: int, seeds: int, seed: int = 0) -> list[list[TensorDict]]:
    gen = torch.Generator().manual_seed(seed)
    return [[make_batch(gen) for _ in range(seeds)] for _ in range(steps)]


def noise_for(stacked: StackedSACUpdater, step: int, seeds: int) -> torch.Tensor:
    """The noise each seed's SACUpdater draws after ``torch.manual_seed(1000 + 10 step + i)``."""
    draws = []
    for i in range(seeds):
        torch.manual_seed(1000 + 10 * step + i)
        draws.append(stacked.draw_noise(B))
    return torch.stack(draws)


def assert_same_state(single: dict, stacked: dict) -> None:
    for key, value in single["loss_module"].items():
        torch.testing.assert_close(stacked["loss_module"][key], value, **TOL, msg=key)
    assert single["optimizer"]["state"].keys() == stacked["optimizer"]["state"].keys()
    for index, state in single["optimizer"]["state"].items():
        other = stacked["optimizer"]["state"][index]
        assert torch.equal(other["step"], state["step"])
        torch.testing.assert_close(other["exp_avg"], state["exp_avg"], **TOL)
        torch.testing.assert_close(other["exp_avg_sq"], state["exp_avg_sq"], **TOL)
    assert single["skipped_updates"] == stacked["skipped_updates"]
    assert single["consecutive_skips"] == stacked["consecutive_skips"]


def frozen_copy(stacked: StackedSACUpdater, seed: int) -> list[torch.Tensor]:
    """Seed ``seed``'s weights, targets, log_alpha, Adam moments and steps, copied."""
    tensors = [t[seed].clone() for t in (*stacked.actor_params.values(),
                                         *stacked.critic_params.values(),
                                         *stacked.target_params.values(), stacked.log_alpha)]
    for state in stacked.optimizer.state:
        for name in ("exp_avg", "exp_avg_sq", "step"):
            tensors += [t[seed].clone() for t in state[name]]
    return tensors


class TestAgainstSACUpdater:
    def test_metrics_keys_and_td_error(self):
        stacked = StackedSACUpdater([make_updater(0), make_updater(1)])
        batches = data(1, 2)[0]
        out = stacked.update(batches)
        single = make_updater(0).update(make_batch(torch.Generator().manual_seed(0)))
        for metrics in out:
            assert sorted(metrics.keys()) == sorted(single.keys())
            assert metrics.batch_size == torch.Size([])
            assert int(metrics["skipped"]) == 0
        for batch in batches:
            assert batch["td_error"].shape == (B,)

    @pytest.mark.parametrize("seeds", [1, 2])
    def test_same_numbers_as_independent_updaters(self, seeds):
        singles = [make_updater(i) for i in range(seeds)]
        stacked = StackedSACUpdater([make_updater(i) for i in range(seeds)])
        for step, batches in enumerate(data(6, seeds)):
            expected = []
            for i, u in enumerate(singles):
                torch.manual_seed(1000 + 10 * step + i)  # SACLoss draws its noise inside
                expected.append(u.update(batches[i].clone()))
            got = stacked.update([b.clone() for b in batches],
                                 noise=noise_for(stacked, step, seeds))
            for e, g in zip(expected, got):
                for key in e.keys():
                    torch.testing.assert_close(g[key].float(), e[key].float(), **TOL, msg=key)
        for u, state in zip(singles, stacked.state_dict()):
            assert_same_state(u.state_dict(), state)

    def test_default_noise_is_the_global_stream_as_sacloss_draws_it(self):
        single, stacked = make_updater(0), StackedSACUpdater([make_updater(0)])
        for batches in data(3, 1):
            torch.manual_seed(7)
            expected = single.update(batches[0].clone())
            torch.manual_seed(7)
            got = stacked.update([batches[0].clone()])[0]
            torch.testing.assert_close(got["loss_actor"], expected["loss_actor"], **TOL)
        assert_same_state(single.state_dict(), stacked.state_dict()[0])

    def test_contexts_give_each_seed_its_own_stream(self):
        states = [torch.Generator().manual_seed(50 + i).get_state() for i in range(2)]

        def stream(i: int) -> contextlib.AbstractContextManager:
            @contextlib.contextmanager
            def active():  # the seed's torch state in, saved back on the way out
                torch.set_rng_state(states[i])
                yield
                states[i] = torch.get_rng_state()

            return active()

        singles = [make_updater(i) for i in range(2)]
        stacked = StackedSACUpdater([make_updater(i) for i in range(2)],
                                    contexts=[lambda i=i: stream(i) for i in range(2)])
        single_states = [torch.Generator().manual_seed(50 + i).get_state() for i in range(2)]
        for batches in data(3, 2):
            for i, u in enumerate(singles):
                torch.set_rng_state(single_states[i])
                u.update(batches[i].clone())
                single_states[i] = torch.get_rng_state()
            torch.manual_seed(123)  # whatever the global stream is, the seeds use their own
            stacked.update([b.clone() for b in batches])
        for u, state in zip(singles, stacked.state_dict()):
            assert_same_state(u.state_dict(), state)

    def test_losses_match_sacloss_under_bf16(self):
        single, stacked = make_updater(0), StackedSACUpdater([make_updater(0)])
        batch = data(1, 1)[0][0]
        with autocast("bf16", "cpu"):
            torch.manual_seed(3)
            expected = single.loss_module(batch.clone())
            torch.manual_seed(3)
            got = stacked.losses([batch.clone()], stacked.draw_noise(B)[None])
        for key in ("loss_actor", "loss_qvalue", "loss_alpha", "entropy"):
            assert got[key].dtype == torch.float32
            torch.testing.assert_close(got[key][0], expected[key], atol=1e-2, rtol=1e-2)


class TestIsolation:
    def test_gradient_of_seed_i_is_zero_for_seed_j(self):
        stacked = StackedSACUpdater([make_updater(i) for i in range(3)])
        out = stacked.losses(data(1, 3)[0], noise_for(stacked, 0, 3))
        leaves = [*stacked.actor_params.values(), *stacked.critic_params.values(),
                  stacked.log_alpha]
        for i in range(3):
            total = out["loss_actor"][i] + out["loss_qvalue"][i] + out["loss_alpha"][i]
            grads = torch.autograd.grad(total, leaves, retain_graph=True)
            for grad in grads:
                for j in range(3):
                    if j != i:
                        assert torch.count_nonzero(grad[j]) == 0
            assert all(torch.count_nonzero(g[i]) > 0 for g in grads[:-1])

    def test_changing_seed_j_data_leaves_seed_i_unchanged(self):
        results = []
        for other in (0, 1):
            stacked = StackedSACUpdater([make_updater(0), make_updater(1)])
            batches = data(3, 2)
            replaced = data(3, 2, seed=99)
            for step in range(3):
                if other:
                    batches[step][1] = replaced[step][1]
                stacked.update(batches[step], noise=noise_for(stacked, step, 2))
            results.append(stacked.state_dict()[0]["loss_module"])
        for key, value in results[0].items():
            assert torch.equal(value, results[1][key]), key

    def test_inactive_seed_does_not_move(self):
        stacked = StackedSACUpdater([make_updater(0), make_updater(1)])
        stacked.update(data(1, 2)[0])  # both have Adam state now
        before = frozen_copy(stacked, 1)
        moving = frozen_copy(stacked, 0)
        out = stacked.update([data(1, 2, seed=5)[0][0], None], active=[True, False])
        assert out[1] is None and int(out[0]["skipped"]) == 0
        assert all(torch.equal(a, b) for a, b in zip(before, frozen_copy(stacked, 1)))
        assert not all(torch.equal(a, b) for a, b in zip(moving, frozen_copy(stacked, 0)))
        assert stacked.optimizer.steps(0).tolist() == [2.0, 1.0]
        assert [u.skipped_updates for u in stacked.updaters] == [0, 0]
        assert stacked.update([None, None], active=[False, False]) == [None, None]

    def test_nan_batch_skips_only_its_seed(self):
        singles = [make_updater(0)]
        stacked = StackedSACUpdater([make_updater(0), make_updater(1)])
        stacked.update(data(1, 2)[0], noise=noise_for(stacked, 0, 2))
        torch.manual_seed(1000)
        singles[0].update(data(1, 2)[0][0])  # same noise as noise_for(step 0, seed 0)
        gen = torch.Generator().manual_seed(3)
        good, bad = make_batch(gen), make_batch(gen, nan=True)
        before = frozen_copy(stacked, 1)
        torch.manual_seed(1010)
        singles[0].update(good.clone())
        out = stacked.update([good.clone(), bad], noise=noise_for(stacked, 1, 2))
        assert [int(m["skipped"]) for m in out] == [0, 1]
        assert all(torch.equal(a, b) for a, b in zip(before, frozen_copy(stacked, 1)))
        assert [u.skipped_updates for u in stacked.updaters] == [0, 1]
        assert [u.consecutive_skips for u in stacked.updaters] == [0, 1]
        assert_same_state(singles[0].state_dict(), stacked.state_dict()[0])
        stacked.update(data(1, 2, seed=8)[0])  # a finite step resets the run of skips
        assert [u.consecutive_skips for u in stacked.updaters] == [0, 0]
        assert stacked.updaters[1].skipped_updates == 1


class TestPrecisionAndState:
    def test_bf16_smoke(self):
        stacked = StackedSACUpdater([make_updater(0), make_updater(1)])
        with autocast("bf16", "cpu"):
            for batches in data(3, 2):
                out = stacked.update(batches)
        for metrics in out:
            assert int(metrics["skipped"]) == 0
            assert all(torch.isfinite(metrics[k]) for k in stacked.metric_keys)
        for state in stacked.state_dict():
            for value in state["loss_module"].values():
                assert value.dtype in (torch.float32,) and torch.isfinite(value).all()

    def test_state_dict_round_trip_single_and_stacked(self):
        stacked = StackedSACUpdater([make_updater(0), make_updater(1)])
        for step, batches in enumerate(data(2, 2)):
            stacked.update(batches, noise=noise_for(stacked, step, 2))
        states = stacked.state_dict()
        for value in states[0]["loss_module"].values():  # own storage, not the stacked one
            assert value.untyped_storage().nbytes() == value.numel() * value.element_size()
        resumed = [make_updater(5), make_updater(6)]  # other inits: all must be overwritten
        for u, state in zip(resumed, states):
            u.load_state_dict(state)
        again = StackedSACUpdater([make_updater(7), make_updater(8)])
        again.load_state_dict(states)
        for step, batches in enumerate(data(2, 2, seed=4), 2):
            for i, u in enumerate(resumed):
                torch.manual_seed(1000 + 10 * step + i)
                u.update(batches[i].clone())
            noise = noise_for(stacked, step, 2)
            stacked.update([b.clone() for b in batches], noise=noise)
            again.update([b.clone() for b in batches], noise=noise)
        for u, a, b in zip(resumed, stacked.state_dict(), again.state_dict()):
            assert_same_state(u.state_dict(), a)
            assert_same_state(u.state_dict(), b)

    def test_one_seed_state_dict(self):
        stacked = StackedSACUpdater([make_updater(0), make_updater(1)])
        for step, batches in enumerate(data(2, 2)):
            stacked.update(batches, noise=noise_for(stacked, step, 2))
        states = stacked.state_dict()
        assert_same_state(states[1], stacked.seed_state_dict(1))
        other = StackedSACUpdater([make_updater(3), make_updater(4)])
        other.load_seed_state_dict(1, states[1])
        assert_same_state(states[1], other.seed_state_dict(1))
        with pytest.raises(AssertionError):  # seed 0 kept its own (untrained) state
            assert_same_state(states[0], other.seed_state_dict(0))

    def test_live_views_and_updaters_still_usable(self):
        # an updater that ran before stacking holds torchrl's cached critic aliases and
        # GuardedUpdater's Polyak aliases: after the stacking (and a sync) its own update must
        # read and write the live tensors, bit for bit as an updater loaded with its state
        u = make_updater(0)
        batches = data(4, 1)
        torch.manual_seed(1)
        u.update(batches[0][0].clone())
        stacked = StackedSACUpdater([u, make_updater(1)])
        stacked.update([batches[1][0], data(1, 1)[0][0]], noise=noise_for(stacked, 0, 2))
        twin = make_updater(5)
        twin.load_state_dict(stacked.state_dict()[0])  # syncs the Adam state into u too
        for step in (2, 3):
            for x in (u, twin):
                torch.manual_seed(step)
                x.update(batches[step][0].clone())
        ours, theirs = u.state_dict(), twin.state_dict()
        for key, value in theirs["loss_module"].items():
            assert torch.equal(ours["loss_module"][key], value), key
        for index, state in theirs["optimizer"]["state"].items():
            for name, value in state.items():
                assert torch.equal(ours["optimizer"]["state"][index][name], value), name
        loss = u.loss_module
        assert torch.equal(next(iter(stacked.actor_params.values()))[0],
                           next(iter(loss.actor_network_params.values(True, True))))
        assert torch.equal(next(iter(stacked.target_params.values()))[0],
                           next(iter(loss.target_qvalue_network_params.values(True, True))))

    def test_compiled_loss_matches_eager(self):
        # aot_eager: dynamo and AOTAutograd trace the stacked loss, no C++ compiler needed
        eager = StackedSACUpdater([make_updater(0), make_updater(1)])
        compiled = StackedSACUpdater([make_updater(0), make_updater(1)],
                                     compile={"backend": "aot_eager"})
        for step, batches in enumerate(data(2, 2)):
            noise = noise_for(eager, step, 2)
            eager.update([b.clone() for b in batches], noise=noise)
            compiled.update([b.clone() for b in batches], noise=noise)
        assert compiled.compiled
        for a, b in zip(eager.state_dict(), compiled.state_dict()):
            assert_same_state(a, b)

    def test_drop_loss_cache_fails_loudly(self):
        with pytest.raises(RuntimeError, match="_erase_cache"):
            drop_loss_cache(nn.Module())


class TestErrors:
    def test_mismatched_updaters(self):
        with pytest.raises(ValueError, match="differs"):
            StackedSACUpdater([make_updater(0), make_updater(1, cells=(8, 8))])
        with pytest.raises(ValueError, match="differs"):
            StackedSACUpdater([make_updater(0), make_updater(1, gamma=0.9)])
        with pytest.raises(ValueError, match="differs"):
            StackedSACUpdater([make_updater(0), make_updater(1, actor_lr=1e-3)])
        with pytest.raises(ValueError, match="twice"):
            u = make_updater(0)
            StackedSACUpdater([u, u])
        with pytest.raises(ValueError, match="SACUpdaters only"):
            StackedSACUpdater([make_updater(0), object()])
        with pytest.raises(ValueError, match="at least one"):
            StackedSACUpdater([])

    def test_wrong_batches(self):
        stacked = StackedSACUpdater([make_updater(0), make_updater(1)])
        batches = data(1, 3)[0]
        with pytest.raises(ValueError, match="3 batches"):
            stacked.update(batches)
        with pytest.raises(ValueError, match="no batch"):
            stacked.update([batches[0], None])
        with pytest.raises(ValueError, match="batch size"):
            stacked.update([batches[0], batches[1][:4]])
        with pytest.raises(ValueError, match="noise"):
            stacked.update(batches[:2], noise=torch.zeros(2, 2, B + 1, ACT))
        with pytest.raises(ValueError, match="state dicts"):
            stacked.load_state_dict(stacked.state_dict()[:1])


def test_stacked_adam_matches_torch_adam_per_seed():
    torch.manual_seed(0)
    start = torch.randn(3, 4, 5)
    torch_params = [nn.Parameter(start[i].clone()) for i in range(3)]
    optims = [torch.optim.Adam([p], lr=0.01, fused=True) for p in torch_params]
    stacked = start.clone().requires_grad_()
    hyper = {k: v for k, v in optims[0].param_groups[0].items() if k != "params"}
    adam = StackedAdam([{**hyper, "params": [stacked]}], num_seeds=3)
    masks = [[True, True, True], [True, False, True], [False, False, True]]
    for mask in masks:
        grad = torch.randn(3, 4, 5)
        for i, (p, opt) in enumerate(zip(torch_params, optims)):
            if mask[i]:
                p.grad = grad[i].clone()
                opt.step()
        stacked.grad = grad
        adam.step(torch.tensor(mask))
    for i, (p, opt) in enumerate(zip(torch_params, optims)):
        assert torch.equal(stacked.detach()[i], p.detach())
        assert torch.equal(adam.state[0]["exp_avg"][0][i], opt.state[p]["exp_avg"])
        assert float(adam.steps(0)[i]) == float(opt.state[p]["step"])
    with pytest.raises(ValueError, match="amsgrad"):
        StackedAdam([{**hyper, "amsgrad": True, "params": [stacked]}], num_seeds=3)
