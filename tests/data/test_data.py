import pytest
import torch
from tests._helpers import make_tiny_model_env
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from torchrl_cvae.data import (
    TRANSITION_KEYS,
    branched_rollout,
    drop_nonfinite,
    rollout_length,
    sample_mixed,
    split_batch_size,
)


def buffer_of(value: float, n: int = 500) -> TensorDictReplayBuffer:
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(n))
    flag = torch.zeros(n, 1, dtype=torch.bool)
    rb.extend(
        TensorDict(
            observation=torch.full((n, 3), value),
            action=torch.full((n, 2), value),
            next=TensorDict(
                observation=torch.full((n, 3), value),
                reward=torch.full((n, 1), value),
                done=flag,
                terminated=flag,
                truncated=flag,
                batch_size=[n],
            ),
            batch_size=[n],
        )
    )
    return rb


class TestSampleMixed:
    @pytest.mark.parametrize(
        "batch_size, ratio", [(256, 0.05), (256, 0.5), (100, 0.0), (100, 1.0), (7, 0.3)]
    )
    def test_exact_split(self, batch_size, ratio):
        batch = sample_mixed(buffer_of(1.0), buffer_of(0.0), batch_size, ratio)
        n_real = int(round(batch_size * ratio))
        assert batch.shape == (batch_size,)
        assert int(batch["observation"][:, 0].sum()) == n_real  # every batch, not on average
        assert set(batch.keys(True, True)) == set(TRANSITION_KEYS)

    def test_empty_model_buffer_gives_real_only(self):
        empty = TensorDictReplayBuffer(storage=LazyTensorStorage(10))
        batch = sample_mixed(buffer_of(1.0), empty, 64, 0.05)
        assert batch.shape == (64,) and bool((batch["observation"] == 1).all())

    def test_split_batch_size(self):
        assert split_batch_size(256, 0.05) == (13, 243)
        with pytest.raises(ValueError, match=r"real_ratio must be in \[0, 1\], got 1.5"):
            split_batch_size(256, 1.5)


def test_rollout_length_schedule():
    assert [rollout_length(e, [1, 15, 1, 1]) for e in (0, 5, 100)] == [1, 1, 1]
    assert [rollout_length(e, [20, 150, 1, 15]) for e in (0, 20, 85, 150, 400)] == [1, 1, 8, 15, 15]
    with pytest.raises(ValueError, match="epoch_a, epoch_b, k_a, k_b"):
        rollout_length(3, [1, 2, 3])


class TestBranchedRollout:
    def make(self, termination_fn=None):
        return make_tiny_model_env(termination_fn)

    def test_shapes_keys_and_flattening(self):
        env, policy = self.make()
        start = buffer_of(0.5).sample(40)  # a replay-buffer sample, as in the trainer
        out = branched_rollout(env, policy, start, horizon=3)
        assert out.shape == (120,) and out.names == [None]
        assert set(out.keys(True, True)) == set(TRANSITION_KEYS)
        assert not out["next", "truncated"].any()

    def test_terminated_branches_restart(self):
        env, policy = self.make(lambda o, a, n: n[..., :1] > 0.0)
        out = branched_rollout(env, policy, buffer_of(0.5).sample(64), horizon=4)
        assert torch.equal(out["next", "done"], out["next", "terminated"])
        out = out.view(64, 4)  # rows are branch-major: [branch, step]
        ended = out["next", "terminated"][:, :-1, 0]
        assert ended.any() and (~ended).any()
        following = out["observation"][:, 1:]
        # a terminated branch starts again from its start state (all 0.5), the others go on
        torch.testing.assert_close(following[ended], torch.full_like(following[ended], 0.5))
        torch.testing.assert_close(following[~ended], out["next", "observation"][:, :-1][~ended])

    def test_bad_horizon(self):
        env, policy = self.make()
        with pytest.raises(ValueError, match="horizon must be >= 1"):
            branched_rollout(env, policy, buffer_of(0.5).sample(4), horizon=0)

    def test_in_chunks_it_is_the_chunks_rolled_out_one_after_another(self):
        env, policy = self.make(lambda o, a, n: n[..., :1] > 0.0)  # restarts within a chunk
        start = TensorDict(observation=torch.randn(40, 3), batch_size=[40])
        torch.manual_seed(0)
        chunked = branched_rollout(env, policy, start, horizon=3, chunk_size=16)  # 16 + 16 + 8
        torch.manual_seed(0)
        parts = [
            branched_rollout(env, policy, start[i : i + 16], horizon=3, chunk_size=None)
            for i in (0, 16, 32)
        ]
        assert chunked.shape == (120,) and chunked["next", "terminated"].any()
        assert (chunked == torch.cat(parts)).all()
        # branch-major, as in one piece: rows 3i..3i+2 are branch i, from start state i
        torch.testing.assert_close(chunked["observation"][::3], start["observation"])
        with pytest.raises(ValueError, match="chunk_size must be >= 1 or None, got 0"):
            branched_rollout(env, policy, start, horizon=1, chunk_size=0)


def test_drop_nonfinite_keeps_finite_rows_in_order():
    rows = buffer_of(0.5, n=6)[:]
    rows["next", "observation"][1, 2] = float("nan")
    rows["next", "reward"][4] = float("inf")
    rows["observation"][5] = float("nan")  # a real step after a simulator blow-up
    rows["action"] = torch.arange(6.0).unsqueeze(-1).expand(6, 2)
    kept, dropped = drop_nonfinite(rows)
    assert dropped == 3
    assert kept["action"][:, 0].tolist() == [0.0, 2.0, 3.0]
