"""End-to-end runs of the scripts in a subprocess."""

import json

import pytest
from tests._helpers import run_script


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
