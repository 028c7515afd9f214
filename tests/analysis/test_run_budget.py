"""The generated budget page of the planned runs (results/BUDGET.md)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from torchrl_cvae.analysis import run_budget

ROOT = Path(__file__).resolve().parents[2]
HOUR = 3600.0


def _run(folder: Path, rows: list[tuple[int, float]], state: str | None, task="reacher",
         algorithm="mbpo", gate: str | None = None, random_frames=5000,
         precision: str | None = None) -> None:
    """A run folder: config.yaml, a metrics.csv of (env steps, phase seconds) rows split over two
    time/* columns, and a status.json in ``state``."""
    folder.mkdir(parents=True)
    gate_yaml = f"gate:\n  name: {gate}\n" if gate else "gate: null\n"
    precision_yaml = f"precision: {precision}\n" if precision else ""  # older runs have none
    (folder / "config.yaml").write_text(
        f"task:\n  name: {task}\n  init_random_frames: {random_frames}\n"
        f"algorithm:\n  name: {algorithm}\n" + gate_yaml + precision_yaml
    )
    lines = ["env_steps,eval/return_mean,time/env,time/policy"]
    lines += [f"{steps},1.0,{seconds / 4},{seconds * 3 / 4}" for steps, seconds in rows]
    (folder / "metrics.csv").write_text("\n".join(lines) + "\n")
    if state is not None:
        (folder / "status.json").write_text(json.dumps({"state": state}))


def _plan(results: Path, entries: list[dict]) -> None:
    (results / "plan.yaml").write_text(json.dumps(entries))  # JSON is YAML


@pytest.fixture
def results(tmp_path: Path) -> Path:
    results = tmp_path / "results"
    # two measured Reacher MBPO runs: random-phase intervals of 2,500 env steps at 5 s and 10 s
    # (0.002 and 0.004 s per step), learning intervals of 250 steps at 100, 200 and 50,000 s
    # (a suspended machine: the median leaves it out)
    _run(results / "old" / "runs" / "mbpo" / "seed0",
         [(2500, 5), (5000, 5), (5250, 100), (5500, 200), (5750, 50_000)], "finished")
    _run(results / "old" / "runs" / "mbpo" / "seed1",
         [(2500, 10), (5000, 10), (5250, 200)], "finished")
    # a gated run of the same task and algorithm counts apart
    _run(results / "old" / "runs" / "mbpo_gated" / "seed0", [(5000, 1), (5250, 1)], "finished",
         gate="macura")
    # the planned experiment: seed 0 finished, seed 1 under way at 5,250, seed 2 absent
    _run(results / "new" / "runs" / "mbpo" / "seed0", [(5000, 1), (10000, 1)], "finished")
    _run(results / "new" / "runs" / "mbpo" / "seed1", [(5000, 1), (5250, 1)], "running")
    # a bf16 run counts apart too; an fp32 run that says so counts with those that do not
    _run(results / "old" / "runs_bf16" / "mbpo" / "seed0", [(5000, 2), (5250, 3)], "finished",
         precision="bf16")
    _run(results / "old" / "runs_fp32" / "mbpo" / "seed0", [(2500, 5), (5000, 5), (5250, 200)],
         "finished", precision="fp32")
    _plan(results, [
        dict(experiment="new", why="claim (x)", task="reacher", algorithms=["mbpo", "sac"],
             seeds=[0, 1, 2], env_steps=10000),
        dict(experiment="old", why="claim (y)", task="reacher", algorithms=["mbpo"],
             seeds=[0], env_steps=10000, precision="bf16", runs="runs_bf16/{algorithm}/seed{seed}"),
    ])
    return results


def test_costs_are_medians_per_phase_and_gated_runs_count_apart(results):
    costs = run_budget.measured_costs(results)
    # run costs: seed0 random 0.002, learning median(0.4, 0.8, 200) = 0.8; seed1 0.004, 0.8;
    # the planned runs: 1/5000 and 1/5000 (seed0), 1/5000 and 1/250 (seed1)
    # and the fp32 run that says so: 0.002 and 0.8
    mbpo = costs["reacher/mbpo"]
    assert mbpo.runs == 5
    assert mbpo.random == pytest.approx(0.002)
    assert mbpo.learning == pytest.approx(0.8)
    assert costs["reacher/mbpo+macura"].runs == 1
    bf16 = costs["reacher/mbpo@bf16"]
    assert (bf16.runs, bf16.random, bf16.learning) == (1, pytest.approx(2 / 5000), 0.012)


def test_rows_count_runs_and_price_what_is_left(results):
    costs = run_budget.measured_costs(results)
    conf = ROOT / "torchrl_cvae" / "pipeline" / "conf"
    plan = json.loads((results / "plan.yaml").read_text())
    mbpo, sac, mbpo_bf16 = run_budget.plan_rows(plan, results, costs, conf)
    assert mbpo_bf16.algorithm == "mbpo@bf16" and mbpo_bf16.cost == costs["reacher/mbpo@bf16"]
    assert mbpo_bf16.finished == 1 and mbpo_bf16.hours_left == 0
    assert (mbpo.finished, mbpo.under_way, mbpo.not_started) == (1, [5250], 1)
    cost = costs["reacher/mbpo"]
    # seed 1: 4,750 learning steps left; seed 2: the whole random phase and 5,000 learning steps
    expected = 4750 * cost.learning + 5000 * cost.random + 5000 * cost.learning
    assert mbpo.hours_left == pytest.approx(expected / HOUR)
    assert sac.cost is None and sac.hours_left is None and sac.not_started == 3


def test_the_page_is_written_checked_and_says_what_is_not_measured(results):
    assert run_budget.main(["--results", str(results)]) == 0
    text = (results / "BUDGET.md").read_text()
    assert "| new | claim (x) | reacher | `mbpo` | 3 | 10,000 | 1 | 1 (5,250) | 1 |" in text
    assert "| old | claim (y) | reacher | `mbpo@bf16` | 1 | 10,000 | 1 | 0 | 0 |" in text
    assert "**Left:** 5 of 7 runs" in text and "not measured: `reacher/sac`." in text
    assert run_budget.main(["--results", str(results), "--check"]) == 0
    _run(results / "new" / "runs" / "mbpo" / "seed2", [(5000, 1)], "running")
    assert run_budget.main(["--results", str(results), "--check"]) == 1
    assert run_budget.main(["--results", str(results / "absent")]) == 2


def test_the_committed_budget_page_is_up_to_date():
    assert run_budget.main(["--results", str(ROOT / "results"), "--check"]) == 0, (
        "results/BUDGET.md is out of date: python -m torchrl_cvae.analysis.run_budget"
    )


def test_runs_kept_aside_measure_the_cost_too(results):
    """A run stopped by a shutdown (runs_interrupted/) or run again (runs_rerun/) ran the same
    code: its intervals price the plan like a finished run's."""
    before = run_budget.measured_costs(results)["reacher/mbpo"]
    _run(results / "new" / "runs_interrupted" / "2026-01-01" / "mbpo" / "seed2",
         [(5000, 1), (5250, 1)], "running")
    _run(results / "new" / "runs_rerun" / "mbpo" / "seed0", [(5000, 1), (5250, 1)], "finished")
    after = run_budget.measured_costs(results)["reacher/mbpo"]
    assert after.runs == before.runs + 2
    # learning costs 1/5000, 1/250 (x3: new seed 1 and the two added), 0.8 (x2): median 1/250
    assert after.learning == pytest.approx(1 / 250)
