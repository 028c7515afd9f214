"""End-to-end runs of the scripts in a subprocess."""

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from tests._helpers import run_script

SYNC = Path(__file__).parents[1] / "scripts" / "sync_results.sh"


@pytest.mark.slow
def test_world_model_demo(tmp_path):
    out = tmp_path / "demo.json"
    proc = run_script(
        "world_model_demo.py", "--steps", "400", "--no-progress", "--out", str(out), timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    assert f"metrics written to {out}" in proc.stdout
    metrics = json.loads(out.read_text())["metrics"]
    assert metrics["num_train"] + metrics["num_holdout"] == 400
    assert metrics["holdout_one_step_mse"] < metrics["holdout_zero_change_mse"]


def test_world_model_demo_rejects_bad_steps():
    proc = run_script("world_model_demo.py", "--steps", "3", timeout=120)
    assert proc.returncode == 2 and "--steps must be at least 50, got 3" in proc.stderr


def _provenance(run, time: str, root: str = "") -> None:
    line = {"time": time, "argv": [f"run_dir={root}/results/exp/{run.parent.name}/{run.name}"]}
    (run / "provenance.jsonl").write_text(json.dumps(line) + "\n")


def test_sync_results_copies_what_the_runs_wrote_and_never_overwrites_a_run(tmp_path):
    """scripts/sync_results.sh: runs without checkpoints, trajectories, logs; the worktree's path
    made relative; a seed started over goes to runs_rerun/."""
    repo, worktree = tmp_path / "repo", tmp_path / "exp_abc"
    (repo / "scripts").mkdir(parents=True)
    shutil.copy(SYNC, repo / "scripts")
    src = worktree / "results" / "exp"
    for seed in (0, 1):
        run = src / "runs" / "mbpo" / f"seed{seed}"
        run.mkdir(parents=True)
        (run / "metrics.csv").write_text(f"env_steps\n{seed}\n")
        (run / "checkpoint.pt").write_bytes(b"x")
        (run / "checkpoint_5500.pt").write_bytes(b"x")
        (run / "checkpoint.pt.tmp").write_bytes(b"x")
        _provenance(run, f"2026-01-0{seed + 1}", root=str(worktree))
    (src / "trajectories").mkdir()
    (src / "trajectories" / "mbpo_seed0.json").write_text("{}")
    (src / "run_mbpo_0.log").write_text("log\n")
    (src / "README.md").write_text("the worktree's copy\n")
    (src / "queue.sh").write_text("# the worktree's copy\n")
    dst = repo / "results" / "exp"
    here = dst / "runs" / "mbpo" / "seed1"  # seed 1 is here already, as another run
    here.mkdir(parents=True)
    (here / "metrics.csv").write_text("env_steps\nkept\n")
    _provenance(here, "2025-12-31")

    proc = subprocess.run(
        ["bash", str(repo / "scripts" / "sync_results.sh"), str(worktree), "results/exp"],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    copied = sorted(str(p.relative_to(dst)) for p in dst.rglob("*") if p.is_file())
    assert copied == [
        "run_mbpo_0.log",
        "runs/mbpo/seed0/metrics.csv",
        "runs/mbpo/seed0/provenance.jsonl",
        "runs/mbpo/seed1/metrics.csv",
        "runs/mbpo/seed1/provenance.jsonl",
        "runs_rerun/mbpo/seed1/metrics.csv",
        "runs_rerun/mbpo/seed1/provenance.jsonl",
        "trajectories/mbpo_seed0.json",
    ]
    assert (here / "metrics.csv").read_text() == "env_steps\nkept\n"
    assert (dst / "runs_rerun/mbpo/seed1/metrics.csv").read_text() == "env_steps\n1\n"
    provenance = (dst / "runs/mbpo/seed0/provenance.jsonl").read_text()
    assert str(worktree) not in provenance and "run_dir=/results/exp" not in provenance
    assert "run_dir=results/exp/mbpo/seed0" in provenance


def test_sync_results_needs_an_existing_experiment(tmp_path):
    proc = subprocess.run(
        ["bash", str(SYNC), str(tmp_path), "results/nothing"],
        check=False,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "results/nothing does not exist" in proc.stderr
