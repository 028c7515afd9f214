"""End-to-end runs of sota_scripts/cvae_mbpo.py with the smoke preset."""

import os
from pathlib import Path

import pandas as pd
import pytest
import torch
from tests._helpers import compose_run_config, run_script

ROOT = Path(__file__).resolve().parents[2]

from torchrl_cvae.pipeline import train as cvae_mbpo
from torchrl_cvae.pipeline.config import validate
from torchrl_cvae.pipeline.factories import BASE_COLUMNS, MODEL_LOOP_COLUMNS, TIME_COLUMNS
from torchrl_cvae.pipeline.provenance import git_commit, read_provenance
from torchrl_cvae.pipeline.run_dir import RunError


def smoke_cfg(run_dir, *overrides):
    return validate(compose_run_config("preset=smoke", f"run_dir={run_dir}", *overrides))


def csv_without_times(run_dir):
    return pd.read_csv(os.path.join(run_dir, "metrics.csv")).drop(columns=list(TIME_COLUMNS))


def test_smoke_preset_end_to_end(tmp_path):
    """The fast tier's smoke run: the installed command, from a folder outside the checkout."""
    run_dir = tmp_path / "run"
    proc = run_script(
        "torchrl_cvae.pipeline",
        "preset=smoke",
        f"run_dir={run_dir}",
        "progress=true",
        timeout=600,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert f"results: {run_dir}/metrics.csv" in proc.stdout
    assert "eval_return=" in proc.stderr and "t_policy=" in proc.stderr  # the progress bar
    # a quiet console: TorchRL's INFO lines go to the run's log file, not into the bar
    assert "Initialized LazyTensorStorage" not in proc.stderr + proc.stdout
    assert "Initialized LazyTensorStorage" in (run_dir / "run.log").read_text()
    (record,) = read_provenance(run_dir / "provenance.jsonl")
    assert record["overrides"] == ["preset=smoke", f"run_dir={run_dir}", "progress=true"]
    assert (record["commit"], record["dirty"]) == git_commit(str(ROOT))
    assert record["versions"]["torch"] == torch.__version__ and not record["resumed"]
    frame = pd.read_csv(run_dir / "metrics.csv")
    columns = list(frame.columns)
    assert columns[: len(BASE_COLUMNS)] == list(BASE_COLUMNS)
    assert columns[-len(TIME_COLUMNS) :] == list(TIME_COLUMNS)
    assert set(MODEL_LOOP_COLUMNS) <= set(columns)
    # every metric of the CVAE trainer has a column (none dropped), e.g. the reward baseline
    assert frame["model/holdout_constant_reward_mse"].notna().all()
    assert frame["env_steps"].tolist() == [100, 200, 300, 400]
    assert frame["eval/return_mean"].notna().all()
    assert (
        frame["model/holdout_one_step_mse"].iloc[-1]
        < frame["model/holdout_zero_change_mse"].iloc[-1]
    )
    assert (frame["model/rounds"] == [1, 2, 3, 4]).all()
    assert frame["policy/updates"].iloc[-1] == 310  # utd 1, from the batch that reaches step 100
    assert (run_dir / "checkpoint.pt").exists() and (run_dir / "config.yaml").exists()
    state = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    # the real buffer holds exactly the 400 real steps: model rollouts never enter it
    assert state["real_rb"]["data"].shape == (400,)
    assert state["real_rb"]["write_count"] == 400
    assert state["model_rb"]["write_count"] == 4 * 200  # 4 rounds x 200 starts x k=1


def test_bad_config_stops_before_any_work(tmp_path):
    proc = run_script(
        "cvae_mbpo.py",
        "preset=smoke",
        "rollout.real_ratio=2",
        f"run_dir={tmp_path / 'run'}",
        timeout=120,
    )
    assert proc.returncode == 1
    assert "config error: rollout.real_ratio=2.0 must be in [0, 1]." in proc.stderr
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_same_seed_same_csv(tmp_path):
    for name in ("a", "b"):
        cvae_mbpo.train(smoke_cfg(tmp_path / name))
    pd.testing.assert_frame_equal(
        csv_without_times(tmp_path / "a"), csv_without_times(tmp_path / "b")
    )


@pytest.mark.slow
def test_resume_equals_uninterrupted(tmp_path):
    cvae_mbpo.train(smoke_cfg(tmp_path / "full"))  # 4 epochs
    cvae_mbpo.train(smoke_cfg(tmp_path / "split", "total_frames=200"))  # 2 epochs, "killed"
    with pytest.raises(RunError, match="resume=true"):
        cvae_mbpo.train(smoke_cfg(tmp_path / "split"))
    cvae_mbpo.train(smoke_cfg(tmp_path / "split", "resume=true"))  # 2 more
    full, split = csv_without_times(tmp_path / "full"), csv_without_times(tmp_path / "split")
    assert split["env_steps"].tolist() == [100, 200, 300, 400]  # no duplicated row
    starts = read_provenance(tmp_path / "split" / "provenance.jsonl")  # not the refused start
    assert [record["resumed"] for record in starts] == [False, True]
    pd.testing.assert_frame_equal(full, split)


def test_a_run_without_checkpoint_says_how_to_go_on(tmp_path):
    with pytest.raises(RunError, match="has no checkpoint.pt to resume from"):
        cvae_mbpo.train(smoke_cfg(tmp_path / "missing", "resume=true"))
    assert not (tmp_path / "missing").exists()  # a refused resume creates nothing
    (tmp_path / "empty").mkdir()
    with pytest.raises(RunError, match="has no checkpoint.pt to resume from"):
        cvae_mbpo.train(smoke_cfg(tmp_path / "empty", "resume=true"))
    (tmp_path / "early").mkdir()
    (tmp_path / "early" / "metrics.csv").write_text("env_steps\n")  # killed before epoch 1
    with pytest.raises(RunError, match="stopped before its first checkpoint"):
        cvae_mbpo.train(smoke_cfg(tmp_path / "early"))
    with pytest.raises(RunError, match="has no checkpoint.pt to resume from"):
        cvae_mbpo.train(smoke_cfg(tmp_path / "early", "resume=true"))


def test_resume_with_another_config_is_refused(tmp_path):
    cvae_mbpo.train(smoke_cfg(tmp_path / "run", "total_frames=100"))
    with pytest.raises(
        RunError, match=r"differs from the saved run's: policy.lr=0.1 \(saved: 0.0003\)"
    ):
        cvae_mbpo.train(smoke_cfg(tmp_path / "run", "resume=true", "policy.lr=0.1"))
    with pytest.raises(RunError, match=r"compile=True \(saved: False\)\. Resume with the saved"):
        cvae_mbpo.train(smoke_cfg(tmp_path / "run", "resume=true", "compile=true"))


def test_non_finite_updates_stop_the_run(tmp_path, monkeypatch):
    real_sample = cvae_mbpo.sample_mixed

    def poisoned(*args, **kwargs):
        batch = real_sample(*args, **kwargs)
        batch["next", "reward"] = torch.full_like(batch["next", "reward"], float("nan"))
        return batch

    monkeypatch.setattr(cvae_mbpo, "sample_mixed", poisoned)
    with pytest.raises(FloatingPointError, match="20 policy updates in a row had non-finite"):
        cvae_mbpo.train(smoke_cfg(tmp_path / "run", "max_consecutive_nonfinite=20"))
    # the last checkpoint (epoch 1, 100 env steps: written after the first 10 skipped updates,
    # before the 20th stopped the run) is intact and holds only finite values
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)
    assert state["loop"]["env_steps"] == 100


@pytest.mark.slow
def test_wandb_offline(tmp_path, monkeypatch):
    monkeypatch.setenv("WANDB_DIR", str(tmp_path))
    monkeypatch.setenv("WANDB_CONFIG_DIR", str(tmp_path))
    monkeypatch.setenv("WANDB_SILENT", "true")
    cvae_mbpo.train(smoke_cfg(tmp_path / "run", "logger=wandb", "total_frames=200"))
    assert list((tmp_path / "run").rglob("offline-run-*")), "no offline W&B run was written"
    assert len(pd.read_csv(tmp_path / "run" / "metrics.csv")) == 2


@pytest.mark.slow
def test_multi_process_collection(tmp_path):
    run_dir = tmp_path / "run"
    proc = run_script(
        "cvae_mbpo.py",
        "preset=smoke",
        "num_collectors=2",
        "total_frames=200",
        f"run_dir={run_dir}",
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    frame = pd.read_csv(run_dir / "metrics.csv")
    assert frame["env_steps"].tolist() == [100, 200]
    assert frame["policy/updates"].iloc[-1] == 110


@pytest.mark.slow
@pytest.mark.parametrize("task", ["reacher", "reacher3d", "pusher", "swimmer", "hopper"])
def test_every_task_runs(tmp_path, task):
    cvae_mbpo.train(smoke_cfg(tmp_path / "run", f"task={task}", "total_frames=200"))
    frame = pd.read_csv(tmp_path / "run" / "metrics.csv")
    assert frame["env_steps"].tolist() == [100, 200]
    assert frame["eval/return_mean"].notna().all() and frame["model/rounds"].iloc[-1] == 2


@pytest.mark.slow
def test_compiled_sac_updates_in_the_pipeline_resume_exactly(tmp_path, recwarn):
    cvae_mbpo.train(smoke_cfg(tmp_path / "full", "compile=true", "total_frames=300"))
    cvae_mbpo.train(smoke_cfg(tmp_path / "split", "compile=true", "total_frames=200"))
    cvae_mbpo.train(
        smoke_cfg(tmp_path / "split", "compile=true", "total_frames=300", "resume=true")
    )
    full, split = csv_without_times(tmp_path / "full"), csv_without_times(tmp_path / "split")
    assert full["env_steps"].tolist() == [100, 200, 300] and full["policy/updates"].iloc[-1] == 210
    pd.testing.assert_frame_equal(full, split)
    assert not [w for w in recwarn if "torch.compile of the SAC loss failed" in str(w.message)]
