"""The scripts under examples/ run at smoke size on both world models and report what they say.

Each runs through its ``main(argv)`` with FutureWarnings as errors: TorchRL's warning about
states passed to ``reset`` without ``set_state`` is one, and so is its collector's warning about
policy transforms (``auto_register_policy_transforms``).
"""

from __future__ import annotations

import importlib.util
import json
import math
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODELS = pytest.mark.parametrize("model", ["cvae", "ensemble"])


def run_example(name: str, args: str):
    """``examples/<name>.py``'s ``main(args.split())``, loaded from its file as a script is."""
    path = ROOT / "examples" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"example_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    with warnings.catch_warnings():
        warnings.simplefilter("error", FutureWarning)
        return module.main(args.split())


def finite(values) -> bool:
    return len(values) > 0 and all(math.isfinite(v) for v in values)


# 10-step episodes: the random steps span two Reacher targets. (A target constant in the data gets
# the normaliser's floor std, 1e-6, and a new target would be standardised to about 1e5.)
PLANNING_SMOKE = (
    "--real-steps 40 --random-steps 20 --retrain-every 20 --episode-steps 10 --horizon 3 "
    "--candidates 8 --top-k 2 --iterations 2 --max-epochs 1 --eval-episodes 1"
)


@MODELS
@pytest.mark.parametrize("planner, task", [("cem", "inverted_pendulum"), ("mppi", "reacher")])
def test_planning_mpc_reports_returns_and_planning_cost(model, planner, task, tmp_path, capsys):
    out = tmp_path / "runs" / "seed3.json"
    args = f"--model {model} --planner {planner} --task {task} --seed 3 {PLANNING_SMOKE}"
    report = run_example("planning_mpc", f"{args} --out {out}")
    assert json.loads(out.read_text()) == json.loads(json.dumps(report))
    assert report["command"] == f"python examples/planning_mpc.py {args} --out {out}"
    config = report["config"]
    assert [config["model"], config["planner"], config["task"]] == [model, planner, task]
    assert report["seed"] == 3
    assert config["horizon"] == 3 and report["real_steps"] == 40
    assert len(report["eval_returns"]) == 1 and finite(report["eval_returns"])
    assert finite([e["return"] for e in report["train_episodes"]])
    # one planner call per planned real step (20), then one per step of the evaluation episode
    assert report["planning_calls"] > 20
    assert report["planning_seconds_per_step"] > 0
    assert set(report["code"]) == {"commit", "dirty"} and report["versions"]["torchrl"]
    printed = capsys.readouterr().out
    assert "real steps    40" in printed and "s per real step" in printed


def test_planning_mpc_refuses_a_budget_that_is_not_whole_retrain_rounds():
    with pytest.raises(SystemExit):
        run_example("planning_mpc", "--real-steps 50 --retrain-every 20")


@MODELS
def test_dyna_collector_trains_td3_on_imagined_batches(model, tmp_path, capsys):
    out = tmp_path / "dyna.json"
    report = run_example(
        "dyna_collector",
        f"--model {model} --real-steps 100 --episode-steps 20 --model-epochs 1 --branches 4 "
        "--horizon 3 --frames-per-batch 24 --imagined-frames 48 --updates-per-batch 2 "
        f"--batch-size 16 --width 8 --eval-episodes 2 --out {out}",
    )
    assert json.loads(out.read_text())["eval_returns"] == report["eval_returns"]
    assert report["config"]["model"] == model and report["real_steps"] == 100
    assert report["collector_batch_shape"] == [4, 6]  # [branches, frames_per_batch / branches]
    assert report["imagined_frames"] == 48 and report["td3_updates"] == 4
    assert report["branch_restarts"] >= 8  # StepCounter truncates each branch every 3 steps
    assert len(report["eval_returns"]) == 2 and finite(report["eval_returns"])
    assert "TD3 updates; real returns" in capsys.readouterr().out


@MODELS
@pytest.mark.parametrize("norm", ["new-key", "invert"])
def test_transforms_wrap_the_world_model_as_a_real_env(model, norm, capsys):
    report = run_example(
        "transforms",
        f"--model {model} --norm {norm} --task reacher --real-steps 100 --model-epochs 1 "
        "--batch 4 --horizon 3 --steps 7",
    )
    shapes = report["shapes"]
    assert report["batch_size"] == [4, 7]
    assert shapes["observation"] == shapes["next.observation"] == [4, 7, 10]
    assert shapes["next.episode_reward"] == shapes["step_count"] == [4, 7, 1]
    assert ("observation_norm" in shapes) == (norm == "new-key")
    assert report["max_step_count"] == 3  # truncated after 3 steps, restarted from real states
    assert len(report["episode_returns"]) == 8 and finite(report["episode_returns"])
    # start states go in raw; only --norm invert shows the rollout's observation normalised
    assert report["first_observation_raw"] == (norm == "new-key")
    assert report["first_observation_normalised"] == (norm == "invert")
    assert "episodes ended" in capsys.readouterr().out


def test_planning_table_summarises_the_reports_per_task_and_model(tmp_path, capsys):
    for seed, returns, cost in [(0, [10.0, 20.0], 0.2), (1, [30.0, 30.0], 0.4)]:
        path = tmp_path / "reacher" / "cvae" / f"seed{seed}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        report = {"seed": seed, "eval_returns": returns, "real_steps": 1500}
        report["planning_seconds_per_step"] = cost
        report["config"] = {"random_steps": 300}  # episodes that ended by then were random
        report["train_episodes"] = [
            {"real_steps": 300, "return": -seed},
            {"real_steps": 450, "return": 9},
        ]
        path.write_text(json.dumps(report))
    text = run_example("planning_table", str(tmp_path))
    header, rule, row = text.splitlines()
    # each seed's return is the mean of its evaluation episodes
    cells = (
        "reacher | cvae | 2 | 1500 | 22.5 | 15.0 to 30.0 | 0: 15.0, 1: 30.0 | 0.300 (0.200-0.400)"
    )
    cells += " | -0.5"  # the random episodes' mean: seed 0's 0 and seed 1's -1
    assert row == f"| {cells} |"
    assert header.count("|") == rule.count("|") == row.count("|")
    assert capsys.readouterr().out.strip() == text
