"""End-to-end runs of the scripts in a subprocess."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_world_model_demo(tmp_path):
    out = tmp_path / "demo.json"
    proc = subprocess.run(
        [
            sys.executable,
            "sota_scripts/world_model_demo.py",
            "--steps",
            "400",
            "--no-progress",
            "--out",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert f"metrics written to {out}" in proc.stdout
    metrics = json.loads(out.read_text())["metrics"]
    assert metrics["num_train"] + metrics["num_holdout"] == 400
    assert metrics["holdout_one_step_mse"] < metrics["holdout_zero_change_mse"]


def test_world_model_demo_rejects_bad_steps():
    proc = subprocess.run(
        [sys.executable, "sota_scripts/world_model_demo.py", "--steps", "3"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and "--steps must be at least 50, got 3" in proc.stderr
