import os
import random

import numpy as np
import pytest
import torch
from torchrl.envs import DoubleToFloat, GymEnv, StepCounter, TransformedEnv

from torchrl_cvae.envs.gym_state import get_gym_env_state, set_gym_env_state
from torchrl_cvae.utils import (
    CorruptCheckpointError,
    NonFiniteStateError,
    get_rng_state,
    load_checkpoint,
    save_checkpoint,
    set_rng_state,
)


def test_atomic_save_and_load(tmp_path):
    path = str(tmp_path / "ckpt.pt")
    save_checkpoint(path, {"w": torch.arange(3.0), "n": 4})
    save_checkpoint(path, {"w": torch.zeros(3), "n": 5})
    assert load_checkpoint(path)["n"] == 5
    assert not os.path.exists(path + ".tmp")


@pytest.mark.parametrize("cut", [0, 10, -20])
def test_truncated_checkpoint_names_the_file(tmp_path, cut):
    path = str(tmp_path / "ckpt.pt")
    save_checkpoint(path, {"w": torch.arange(1000.0)})
    data = open(path, "rb").read()
    with open(path, "wb") as f:
        f.write(data[:cut])  # a kill or a full disk mid-write of a non-atomic copy
    with pytest.raises(CorruptCheckpointError, match=f"{path} is truncated or not a checkpoint"):
        load_checkpoint(path)


def test_a_file_that_is_not_a_checkpoint_dict(tmp_path):
    path = str(tmp_path / "ckpt.pt")
    torch.save(torch.ones(2), path)
    with pytest.raises(CorruptCheckpointError, match="holds a Tensor, not a checkpoint dict"):
        load_checkpoint(path)


def test_non_finite_state_is_never_written(tmp_path):
    path = str(tmp_path / "ckpt.pt")
    save_checkpoint(path, {"w": torch.ones(2)})
    with pytest.raises(NonFiniteStateError, match="/model/w"):
        save_checkpoint(path, {"model": {"w": torch.tensor([1.0, float("nan")])}})
    assert torch.equal(load_checkpoint(path)["w"], torch.ones(2))  # the previous one survives


def test_missing_checkpoint(tmp_path):
    with pytest.raises(FileNotFoundError, match="resume=true"):
        load_checkpoint(str(tmp_path / "nothing.pt"))


def test_rng_round_trip():
    state = get_rng_state()
    a = (random.random(), np.random.rand(), torch.rand(1))
    set_rng_state(state)
    b = (random.random(), np.random.rand(), torch.rand(1))
    assert a[:2] == b[:2] and torch.equal(a[2], b[2])


def test_gym_env_state_resumes_mid_episode():
    def make():
        env = TransformedEnv(GymEnv("Hopper-v5", max_episode_steps=30), DoubleToFloat())
        env.append_transform(StepCounter())
        env.set_seed(3)
        return env

    torch.manual_seed(0)
    env = make()
    td = env.reset()
    actions = torch.rand(40, 3) * 2 - 1
    for t in range(10):
        td = env.step_and_maybe_reset(td.set("action", actions[t]))[1]
    state, carried = get_gym_env_state(env), td.clone()
    reference = []
    for t in range(10, 40):  # crosses the 30-step truncation and a reset
        out, td = env.step_and_maybe_reset(td.set("action", actions[t]))
        reference.append(out["next", "observation"])
    fresh = make()
    fresh.reset()
    set_gym_env_state(fresh, state)
    td = carried
    for t in range(10, 40):
        out, td = fresh.step_and_maybe_reset(td.set("action", actions[t]))
        assert torch.equal(out["next", "observation"], reference[t - 10]), t


def test_a_failed_write_keeps_the_previous_checkpoint(tmp_path, monkeypatch):
    import errno

    from torchrl_cvae.utils import CheckpointWriteError

    path = str(tmp_path / "ckpt.pt")
    save_checkpoint(path, {"w": torch.ones(2)})

    def disk_fills_midway(obj, f, *args, **kwargs):
        f.write(b"half")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(torch, "save", disk_fills_midway)
    with pytest.raises(CheckpointWriteError, match=r"previous one is intact\. The disk is full"):
        save_checkpoint(path, {"w": torch.zeros(2)})
    monkeypatch.undo()
    assert not os.path.exists(path + ".tmp")
    assert torch.equal(load_checkpoint(path)["w"], torch.ones(2))
