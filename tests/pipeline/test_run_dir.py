"""A run killed at any moment resumes exactly; every refusal of the run folder is one clear line."""

import json
import os
import shutil
from pathlib import Path

import pandas as pd
import pytest
import torch
from tests._helpers import compose_run_config, run_script
from omegaconf import OmegaConf
from tensordict import TensorDictBase
from torchrl.envs.transforms import Transform

ROOT = Path(__file__).resolve().parents[2]

from torchrl_cvae.pipeline import train as cvae_mbpo
from torchrl_cvae.pipeline import run_dir as run_dir_module
from torchrl_cvae.pipeline.config import ConfigError, validate
from torchrl_cvae.pipeline.factories import TIME_COLUMNS
from torchrl_cvae.pipeline.loop_state import run_state
from torchrl_cvae.pipeline import run_guard
from torchrl_cvae.pipeline.run_dir import RunError

# Checkpoints every 20 env steps, rows every 100: most checkpoints fall between two rows.
SHORT = ("preset=smoke", "task.epoch_length=20", "total_frames=300")


def cfg_of(run_dir, *overrides):
    return validate(compose_run_config(*SHORT, f"run_dir={run_dir}", *overrides))


def csv_without_times(run_dir):
    return pd.read_csv(os.path.join(run_dir, "metrics.csv")).drop(columns=list(TIME_COLUMNS))


class SimulatedKill(BaseException):
    """Stands for a SIGKILL: nothing of the run's own clean-up runs after it."""


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("uninterrupted") / "run"
    cvae_mbpo.train(cfg_of(run_dir))
    frame = csv_without_times(run_dir)
    assert frame["env_steps"].tolist() == [100, 200, 300]
    return frame


def kill_at_call(monkeypatch, name, n):
    """Make the n-th call of ``<name>`` in the loop (or, for ``save_checkpoint``, in the run
    guard that writes checkpoints) raise :class:`SimulatedKill`."""
    module = run_guard if name == "save_checkpoint" else cvae_mbpo
    real, calls = getattr(module, name), [0]

    def wrapped(*args, **kwargs):
        calls[0] += 1
        if calls[0] == n:
            raise SimulatedKill(f"{name} call {n}")
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, wrapped)


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, n",
    [
        ("sample_mixed", 5),  # in the SAC block of step 100; last checkpoint at step 80
        ("sample_mixed", 150),  # at step 240: checkpoint at 220, between the rows of 200 and 300
        ("save_checkpoint", 10),  # at step 200, after its row was written, before its checkpoint
    ],
)
def test_a_kill_at_any_moment_then_resume_gives_the_uninterrupted_csv(
    tmp_path, monkeypatch, uninterrupted, name, n
):
    kill_at_call(monkeypatch, name, n)
    with pytest.raises(SimulatedKill):
        cvae_mbpo.train(cfg_of(tmp_path / "run"))
    monkeypatch.undo()
    cvae_mbpo.train(cfg_of(tmp_path / "run", "resume=true"))
    pd.testing.assert_frame_equal(csv_without_times(tmp_path / "run"), uninterrupted)


@pytest.mark.slow
def test_a_run_ended_between_two_rows_extends_exactly(tmp_path, uninterrupted):
    # total_frames=180 ends (and checkpoints) after 80 env steps of the second row's SAC updates
    cvae_mbpo.train(cfg_of(tmp_path / "run", "total_frames=180"))
    moved = tmp_path / "moved" / "run"  # and the folder moved meanwhile: run_dir may change
    shutil.move(tmp_path / "run", moved)
    cvae_mbpo.train(cfg_of(moved, "resume=true"))
    pd.testing.assert_frame_equal(csv_without_times(moved), uninterrupted)


@pytest.fixture
def finished_run(tmp_path):
    run = tmp_path / "run"
    cvae_mbpo.train(
        validate(compose_run_config("preset=smoke", "total_frames=100", f"run_dir={run}"))
    )
    return run


def resume_cfg(run, *overrides):
    return validate(
        compose_run_config(
            "preset=smoke", "total_frames=200", f"run_dir={run}", "resume=true", *overrides
        )
    )


def test_a_fresh_start_into_a_finished_run_is_refused(finished_run):
    with pytest.raises(RunError, match="already holds a run .* pass resume=true"):
        cvae_mbpo.train(resume_cfg(finished_run, "resume=false"))


def test_a_corrupt_checkpoint_names_the_file_and_what_to_do(finished_run):
    ckpt = finished_run / "checkpoint.pt"
    ckpt.write_bytes(ckpt.read_bytes()[:1000])
    before = {p.name: p.read_bytes() for p in finished_run.iterdir()}
    for resume in ("true", "auto"):
        with pytest.raises(RunError, match=rf"{ckpt} is truncated or not a checkpoint .* delete"):
            cvae_mbpo.train(resume_cfg(finished_run, f"resume={resume}", "total_frames=300"))
        # a refused resume changes nothing: no provenance line, no status, no config rewrite
        assert {p.name: p.read_bytes() for p in finished_run.iterdir()} == before


@pytest.mark.parametrize(
    "text, message",
    [("", "is empty"), ("seed: [unclosed\n", "is not valid YAML"), (None, "is missing")],
)
def test_a_broken_config_yaml_names_the_file(finished_run, text, message):
    config = finished_run / "config.yaml"
    if text is None:
        config.unlink()
    else:
        config.write_text(text)
    with pytest.raises(RunError, match=rf"{config} {message}\b.*; start a new run_dir"):
        cvae_mbpo.train(resume_cfg(finished_run))


def test_config_yaml_is_replaced_atomically(finished_run, monkeypatch):
    before = (finished_run / "config.yaml").read_text()

    def killed(src, dst):
        raise SimulatedKill("during the rename of config.yaml")

    monkeypatch.setattr(run_dir_module.os, "replace", killed)
    with pytest.raises(SimulatedKill):
        cvae_mbpo.train(resume_cfg(finished_run))
    monkeypatch.undo()
    assert (finished_run / "config.yaml").read_text() == before  # the old file is intact
    cvae_mbpo.train(resume_cfg(finished_run))  # and the run resumes
    assert len(pd.read_csv(finished_run / "metrics.csv")) == 2


def test_a_run_that_another_live_process_here_runs_is_refused_and_left_as_it_is(tmp_path):
    """A second start of a sweep whose first is still going: resume=auto would clear a folder
    without a checkpoint, and two processes would interleave one CSV."""
    import socket
    import subprocess
    import sys

    run = tmp_path / "run"
    run.mkdir()
    (run / "metrics.csv").write_text("env_steps\n100\n")  # before its first checkpoint
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    try:
        status = {"state": "running", "host": socket.gethostname(), "pid": other.pid}
        (run / "status.json").write_text(json.dumps(status))
        for resume in ("resume=auto", "resume=true", "resume=false"):
            with pytest.raises(RunError, match=rf"is being run by process {other.pid} on this "):
                cvae_mbpo.train(cfg_of(run, resume))
        assert sorted(p.name for p in run.iterdir()) == ["metrics.csv", "status.json"]
        (run / "status.json").write_text(json.dumps({**status, "host": "elsewhere"}))
        with pytest.raises(RunError, match="stopped before its first checkpoint"):
            cvae_mbpo.train(cfg_of(run))  # another host's pid cannot be checked: not refused
    finally:
        other.kill()
        other.wait()
    (run / "status.json").write_text(json.dumps(status))  # its process gone: a killed run
    cvae_mbpo.train(cfg_of(run, "resume=auto", "total_frames=100"))  # started over
    assert json.loads((run / "status.json").read_text())["state"] == "finished"


def test_run_dir_that_is_a_file_or_below_one(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(RunError, match=r"run_dir=.*/file is a file; choose a folder path"):
        cvae_mbpo.train(cfg_of(tmp_path / "file"))
    with pytest.raises(RunError, match=r"run_dir=.*/file/run is below the file .*/file;"):
        cvae_mbpo.train(cfg_of(tmp_path / "file" / "run"))


def test_a_folder_that_cannot_be_written(tmp_path, monkeypatch):
    def denied(cfg, path):
        raise PermissionError(13, "Permission denied", path)

    monkeypatch.setattr(run_dir_module, "write_config", denied)  # as root, chmod would not do
    with pytest.raises(RunError, match=r"cannot write to run_dir=.*/run: Permission denied\."):
        cvae_mbpo.train(cfg_of(tmp_path / "run"))


@pytest.mark.parametrize("where", ["missing", "file"])
def test_setup_errors_print_one_line_without_traceback(tmp_path, where):
    (tmp_path / "file").write_text("")
    extra = ["resume=true"] if where == "missing" else []
    proc = run_script(
        "cvae_mbpo.py", "preset=smoke", f"run_dir={tmp_path / where}", *extra, timeout=300
    )
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    expected = "has no checkpoint.pt to resume from" if where == "missing" else "is a file"
    assert proc.stderr.strip().startswith("error: run_dir=" if where == "file" else "error: resume")
    assert expected in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


# ------------------------------------------------------------------- NaN from the real env


class NaNObservationEvery(Transform):
    """Writes NaN into the observation of every ``period``-th step (a faulty wrapper)."""

    def __init__(self, period):
        super().__init__(in_keys=[], out_keys=[])
        self.period, self.count, self.corrupted = period, 0, 0

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase):
        self.count += 1
        if self.count % self.period == 0:
            self.corrupted += 1
            obs = next_tensordict.get("observation")
            next_tensordict.set("observation", torch.full_like(obs, float("nan")))
        return next_tensordict


@pytest.fixture
def faulty_train_env(monkeypatch):
    """The training env (not the evaluation env) returns a NaN observation every 37th step."""
    made, real_make_env = [], cvae_mbpo.make_env

    def make_env(cfg, seed, device):
        env = real_make_env(cfg, seed, device)
        if seed == cfg.seed:  # the training env; the evaluation env has seed + 10_000
            fault = NaNObservationEvery(37)
            env.insert_transform(1, fault)  # after DoubleToFloat, before NonFiniteGuard
            made.append(fault)
        return env

    monkeypatch.setattr(cvae_mbpo, "make_env", make_env)
    return made


@pytest.mark.slow
def test_nan_from_the_real_env_is_dropped_counted_and_survived(tmp_path, faulty_train_env):
    run = tmp_path / "run"
    cvae_mbpo.train(cfg_of(run))
    (fault,) = faulty_train_env
    assert fault.corrupted == 300 // 37 == 8
    frame = pd.read_csv(run / "metrics.csv")
    assert frame["env_steps"].tolist() == [100, 200, 300]
    assert frame["train/nonfinite_env_steps"].tolist() == [100 // 37, 200 // 37, 8]
    assert frame["eval/return_mean"].notna().all()
    state = torch.load(run / "checkpoint.pt", weights_only=False)
    real = state["real_rb"]["data"]
    assert real.shape == (300 - 8,)  # every other real step is kept
    assert (
        torch.isfinite(real["observation"]).all()
        and torch.isfinite(real["next", "observation"]).all()
    )


def test_too_many_nonfinite_env_steps_stop_the_run(tmp_path, faulty_train_env):
    with pytest.raises(
        FloatingPointError,
        match=r"returned 3 non-finite transitions \(max_nonfinite_env_steps=2\); check the sim",
    ):
        cvae_mbpo.train(cfg_of(tmp_path / "run", "max_nonfinite_env_steps=2"))


def test_checkpoints_kept_at_chosen_env_steps(tmp_path, monkeypatch):
    from torchrl_cvae.utils import load_checkpoint

    taken = []  # the env steps at which the run's state was gathered

    def spy(**kwargs):
        taken.append(kwargs["loop"].env_steps)
        return run_state(**kwargs)

    monkeypatch.setattr(cvae_mbpo, "run_state", spy)
    run = tmp_path / "run"
    cvae_mbpo.train(cfg_of(run, "total_frames=200", "keep_checkpoints_at=[60,200]"))
    # the resume checkpoint every epoch (20 steps); at 60 and 200 the kept copies share its
    # state; then the final checkpoint, with the run's wall time
    assert taken == [*range(20, 201, 20), 200]
    assert sorted(p.name for p in run.glob("checkpoint_*.pt")) == [
        "checkpoint_200.pt",
        "checkpoint_60.pt",
    ]
    assert load_checkpoint(str(run / "checkpoint_60.pt"))["loop"]["env_steps"] == 60
    with pytest.raises(ConfigError, match=r"keep_checkpoints_at\[\]=65 must be a multiple"):
        cfg_of(run, "keep_checkpoints_at=[65]")


def test_a_run_resumes_exactly_from_a_kept_checkpoint(tmp_path, uninterrupted):
    """A kept checkpoint copied over checkpoint.pt rewinds the run to its step (the README's
    recipe for re-running the end of a run with a smaller total_frames)."""
    run = tmp_path / "run"
    cvae_mbpo.train(cfg_of(run, "keep_checkpoints_at=[100]"))
    shutil.copy(run / "checkpoint_100.pt", run / "checkpoint.pt")
    cvae_mbpo.train(cfg_of(run, "keep_checkpoints_at=[100]", "resume=true"))
    pd.testing.assert_frame_equal(csv_without_times(run), uninterrupted)


def test_a_run_saved_before_a_key_was_added_resumes(tmp_path):
    run = tmp_path / "run"
    cvae_mbpo.train(cfg_of(run, "total_frames=100"))
    saved = OmegaConf.load(run / "config.yaml")
    del saved["keep_checkpoints_at"], saved["precision"], saved.model["compile"]  # top, nested
    OmegaConf.save(saved, run / "config.yaml")
    cvae_mbpo.train(cfg_of(run, "total_frames=200", "resume=true"))
    assert pd.read_csv(run / "metrics.csv")["env_steps"].tolist() == [100, 200]


def test_a_full_disk_keeps_the_last_checkpoint_and_says_what_to_free(finished_run, monkeypatch):
    import errno

    from torchrl_cvae.utils import load_checkpoint

    before = (finished_run / "checkpoint.pt").read_bytes()

    def disk_fills_midway(obj, f, *args, **kwargs):
        f.write(b"half a checkpoint")  # some bytes land before the disk is full
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(torch, "save", disk_fills_midway)
    with pytest.raises(RunError) as raised:
        cvae_mbpo.train(resume_cfg(finished_run))
    message = str(raised.value)
    assert "\n" not in message and "the previous one is intact" in message
    assert "The disk is full: free space under" in message and "resume=auto" in message
    monkeypatch.undo()
    # nothing half-written: the old checkpoint loads, no temporary file, whole CSV rows
    assert (finished_run / "checkpoint.pt").read_bytes() == before
    load_checkpoint(str(finished_run / "checkpoint.pt"))
    assert not list(finished_run.glob("*.tmp"))
    assert pd.read_csv(finished_run / "metrics.csv")["env_steps"].notna().all()
    assert json.loads((finished_run / "status.json").read_text())["state"] == "failed"
