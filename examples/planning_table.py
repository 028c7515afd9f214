"""The markdown table of the planning runs: real returns per task and world model, and the
planner's seconds per real step, from the JSON reports of ``examples/planning_mpc.py``.

    python examples/planning_table.py results/planning_mpc/runs

Reads ``<runs>/<task>/<model>/seed<k>.json``. Each row is one task and world model: the mean
over seeds of the evaluation return (each seed's mean over its evaluation episodes), the range
over seeds, each seed's value, the planner's seconds per real step (mean over seeds, and the
range), and for reference the mean return of the episodes that ended during the random steps.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def rows(runs: Path):
    """(task, model, {seed: report}) for every task/model folder under ``runs``, sorted."""
    for folder in sorted(p for p in runs.glob("*/*") if p.is_dir()):
        reports = {}
        for path in folder.glob("seed*.json"):
            report = json.loads(path.read_text())
            reports[report["seed"]] = report
        if reports:
            yield folder.parent.name, folder.name, dict(sorted(reports.items()))


def mean(values):
    return sum(values) / len(values)


def table(runs: Path) -> str:
    lines = [
        "| task | world model | seeds | real steps | return, mean | min-max | per seed "
        "| planning s per real step (min-max) | random episodes, mean return |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for task, model, reports in rows(runs):
        returns = [mean(r["eval_returns"]) for r in reports.values()]
        cost = [r["planning_seconds_per_step"] for r in reports.values()]
        steps = sorted({r["real_steps"] for r in reports.values()})
        per_seed = ", ".join(f"{seed}: {ret:.1f}" for seed, ret in zip(reports, returns))
        random = [
            e["return"]
            for r in reports.values()
            for e in r["train_episodes"]
            if e["real_steps"] <= r["config"]["random_steps"]
        ]
        lines.append(
            f"| {task} | {model} | {len(reports)} | {'/'.join(map(str, steps))} "
            f"| {mean(returns):.1f} | {min(returns):.1f} to {max(returns):.1f} | {per_seed} "
            f"| {mean(cost):.3f} ({min(cost):.3f}-{max(cost):.3f}) | {mean(random):.1f} |"
        )
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, help="the runs folder, <runs>/<task>/<model>/")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    text = table(args.runs)
    print(text)
    return text


if __name__ == "__main__":
    main()
