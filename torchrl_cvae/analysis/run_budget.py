"""The budget page of the planned runs, ``results/BUDGET.md``, generated from the plan and the runs.

    python -m torchrl_cvae.analysis.run_budget            # writes results/BUDGET.md
    python -m torchrl_cvae.analysis.run_budget --check    # exit 1 if it is out of date

``results/plan.yaml`` lists the runs still to make, in the order the cores take them: per entry an
experiment folder, a task, algorithms, seeds, the env steps of each run, and optionally a gate,
a precision (``fp32``, the default, or ``bf16``), variants and the run folders' pattern. For each
entry the page says how many of its runs have finished, how many are under way (and how far) and
how many have not started, by each run folder's ``status.json`` and the last row of its
``metrics.csv``; and what is left of it in core-hours, from the cost per env step measured on the
committed runs of the same task and algorithm (gated runs apart, bf16 runs apart) anywhere under
``results/``, the runs kept aside included (``runs_interrupted/``, ``runs_rerun/``, a control's
``runs_single/``): a run stopped by a shutdown measured its cost as well as a finished one:

* a run's cost per env step is the median, over its evaluation intervals, of the interval's phase
  seconds (the ``time/*`` columns of its row) per env step of the interval, separately for the
  random phase (env steps up to ``task.init_random_frames``) and the learning phase; the median
  leaves out intervals that a suspended machine or a paused process stretched;
* a (task, algorithm) cost is the median over its runs, and the page says how many runs it is
  from; it is each run's share of a core as the runs ran (1 torch thread, 2-3 runs side by
  side on 2 cores), so it is an estimate, and a later part of a run can cost more per env step
  (more data to train the model on);
* what is left of a run is its env steps still to go in each phase times that phase's cost; a
  (task, algorithm) with no committed run is "not measured", and its entry's hours are left out
  of the total.

It reads only the committed files, so that ``--check`` can run anywhere.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import OmegaConf

from torchrl_cvae.analysis.results_index import write_or_check

HEADER = """\
# Budget of the planned runs

What is left of the runs that `plan.yaml` lists, in the order the cores take them. This file is
generated: `python -m torchrl_cvae.analysis.run_budget` from the repository root (`--check`
fails if it is out of date); `torchrl_cvae/analysis/run_budget.py` says how each column is
computed. Finished, under way and not started count each run folder's `status.json` (a folder
without one, or an absent folder, is not started); the costs are medians of seconds per env step
on one core, measured on the committed runs of the same task and algorithm (gated runs apart),
as they ran: estimates, since a later part of a run can cost more.
"""

COLUMNS = (
    "experiment",
    "why",
    "task",
    "algorithm",
    "seeds",
    "env steps",
    "finished",
    "under way (env steps)",
    "not started",
    "s per env step: random, learning (runs)",
    "core-hours left",
)


@dataclass
class Cost:
    """Seconds per env step of one (task, algorithm), and how many runs it is from."""

    random: float
    learning: float
    runs: int


@dataclass
class Row:
    """One row of the page: one algorithm (and variant) of one plan entry."""

    experiment: str
    why: str
    task: str
    algorithm: str
    seeds: int
    env_steps: int
    finished: int = 0
    under_way: list[int] = field(default_factory=list)
    not_started: int = 0
    cost: Cost | None = None
    hours_left: float | None = None


def cost_key(task: str, algorithm: str, gate: str | None, precision: str = "fp32") -> str:
    """``hopper/cvae_mbpo``; ``hopper/cvae_mbpo+macura`` for gated runs, ``hopper/sac@bf16`` for
    runs in bf16 (which cost another amount per env step)."""
    return f"{task}/{algorithm}" + (f"+{gate}" if gate else "") + (
        f"@{precision}" if precision != "fp32" else ""
    )


def read_rows(metrics: Path) -> list[dict[str, str]]:
    with open(metrics, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def run_cost(rows: list[dict[str, str]], random_frames: int) -> tuple[float | None, float | None]:
    """The median seconds per env step of a run's random-phase and learning-phase intervals."""
    phases: dict[str, list[float]] = {"random": [], "learning": []}
    previous = 0
    for row in rows:
        steps = int(float(row["env_steps"]))
        seconds = sum(float(v) for k, v in row.items() if k.startswith("time/") and v)
        if steps > previous and seconds > 0:
            phase = "random" if steps <= random_frames else "learning"
            phases[phase].append(seconds / (steps - previous))
        previous = steps
    random, learning = (statistics.median(v) if v else None for v in phases.values())
    return random, learning


def measured_costs(results: Path) -> dict[str, Cost]:
    """The cost of each (task, algorithm[+gate]) over the committed runs under ``results``."""
    per_key: dict[str, list[tuple[float | None, float | None]]] = {}
    for metrics in sorted(results.glob("*/runs*/**/metrics.csv")):
        config = metrics.parent / "config.yaml"
        if not config.is_file():
            continue
        cfg = OmegaConf.load(config)
        gate = OmegaConf.select(cfg, "gate.name")
        precision = OmegaConf.select(cfg, "precision", default="fp32")
        key = cost_key(cfg.task.name, cfg.algorithm.name, gate, precision)
        rows = read_rows(metrics)
        if rows:
            per_key.setdefault(key, []).append(run_cost(rows, int(cfg.task.init_random_frames)))
    costs = {}
    for key, runs in per_key.items():
        random = [r for r, _ in runs if r is not None]
        learning = [x for _, x in runs if x is not None]
        if random and learning:
            costs[key] = Cost(statistics.median(random), statistics.median(learning), len(runs))
    return costs


def run_progress(run_dir: Path) -> tuple[str, int]:
    """(``finished`` | ``under way`` | ``not started``, env steps of the last CSV row)."""
    status = run_dir / "status.json"
    if not status.is_file():
        return "not started", 0
    state = json.loads(status.read_text(encoding="utf-8")).get("state")
    metrics = run_dir / "metrics.csv"
    rows = read_rows(metrics) if metrics.is_file() else []
    steps = int(float(rows[-1]["env_steps"])) if rows else 0
    return ("finished" if state == "finished" else "under way"), steps


def random_frames_of(task: str, package_conf: Path) -> int:
    """The task's random phase, from the pipeline's task config."""
    return int(OmegaConf.load(package_conf / "task" / f"{task}.yaml").init_random_frames)


def plan_rows(plan: list, results: Path, costs: dict[str, Cost], conf: Path) -> list[Row]:
    """One row per algorithm and variant of each plan entry."""
    rows = []
    for entry in plan:
        pattern = entry.get("runs", "runs/{algorithm}/seed{seed}")
        random_frames = random_frames_of(entry["task"], conf)
        precision = entry.get("precision", "fp32")
        suffix = f"@{precision}" if precision != "fp32" else ""
        for algorithm in entry["algorithms"]:
            for variant in entry.get("variants") or [None]:
                row = Row(
                    experiment=entry["experiment"],
                    why=entry["why"],
                    task=entry["task"],
                    algorithm=algorithm + (f":{variant}" if variant else "") + suffix,
                    seeds=len(entry["seeds"]),
                    env_steps=int(entry["env_steps"]),
                    cost=costs.get(
                        cost_key(entry["task"], algorithm, entry.get("gate"), precision)
                    ),
                )
                seconds = 0.0
                for seed in entry["seeds"]:
                    folder = pattern.format(algorithm=algorithm, variant=variant, seed=seed)
                    state, done = run_progress(results / entry["experiment"] / folder)
                    if state == "finished":
                        row.finished += 1
                        continue
                    if state == "under way":
                        row.under_way.append(done)
                    else:
                        row.not_started += 1
                    if row.cost is not None:
                        random_left = max(0, min(random_frames, row.env_steps) - done)
                        learning_left = row.env_steps - max(done, random_frames, 0)
                        seconds += random_left * row.cost.random
                        seconds += max(0, learning_left) * row.cost.learning
                row.hours_left = None if row.cost is None else seconds / 3600
                rows.append(row)
    return rows


def _cells(row: Row) -> list[str]:
    cost = (
        "not measured"
        if row.cost is None
        else f"{row.cost.random:.3f}, {row.cost.learning:.3f} ({row.cost.runs})"
    )
    under_way = ", ".join(f"{s:,}" for s in sorted(row.under_way)) or "0"
    if row.under_way:
        under_way = f"{len(row.under_way)} ({under_way})"
    return [
        row.experiment,
        row.why,
        row.task,
        f"`{row.algorithm}`",
        str(row.seeds),
        f"{row.env_steps:,}",
        str(row.finished),
        under_way,
        str(row.not_started),
        cost,
        "-" if row.hours_left is None else f"{row.hours_left:.1f}",
    ]


def render(rows: list[Row]) -> str:
    """The page: the header, the table, the totals."""
    lines = [HEADER, "| " + " | ".join(COLUMNS) + " |", "|" + " --- |" * len(COLUMNS)]
    lines += ["| " + " | ".join(_cells(row)) + " |" for row in rows]
    measured = [r.hours_left for r in rows if r.hours_left is not None]
    unmeasured = sorted({f"`{r.task}/{r.algorithm}`" for r in rows if r.hours_left is None})
    runs_left = sum(r.seeds - r.finished for r in rows)
    lines += [
        "",
        f"**Left:** {runs_left} of {sum(r.seeds for r in rows)} runs, "
        f"{sum(measured):.1f} core-hours where measured"
        + (f"; not measured: {', '.join(unmeasured)}." if unmeasured else "."),
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check``, compare) the budget page; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("results"), help="results folder")
    parser.add_argument("--plan", type=Path, default=None, help="default: <results>/plan.yaml")
    parser.add_argument("--out", type=Path, default=None, help="default: <results>/BUDGET.md")
    parser.add_argument("--check", action="store_true", help="exit 1 if the page is out of date")
    args = parser.parse_args(argv)
    plan_file = args.plan or args.results / "plan.yaml"
    if not plan_file.is_file():
        print(f"no plan at {plan_file}", file=sys.stderr)
        return 2
    plan = OmegaConf.to_container(OmegaConf.load(plan_file))
    conf = Path(__file__).resolve().parents[1] / "pipeline" / "conf"
    text = render(plan_rows(plan, args.results, measured_costs(args.results), conf))
    out = args.out or args.results / "BUDGET.md"
    return write_or_check(out, text, args.check, "torchrl_cvae.analysis.run_budget")


if __name__ == "__main__":
    sys.exit(main())
