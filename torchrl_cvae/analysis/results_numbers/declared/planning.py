"""The planning experiment's numbers (``results/planning_mpc``).

Both tables that quote it, the record's and the one in ``docs/pipelines.md``, are recomputed from
the JSON reports of ``examples/planning_mpc.py``: a seed's return is the mean of its evaluation
episodes, a row's return the mean over seeds (with the range and each seed's), the planner's cost
its seconds per real step (mean over seeds, with the range), and the random steps' episodes those
that ended within ``random_steps``.
"""

from __future__ import annotations

from torchrl_cvae.analysis.results_numbers import GIVEN, Files, Scope, Table

__all__ = ["declared", "scopes"]

RECORD = "results/planning_mpc/README.md"
PIPELINES = "docs/pipelines.md"
RUNS = "results/planning_mpc/runs"
TASK_NAMES = {"inverted_pendulum": "InvertedPendulum", "reacher": "Reacher"}


def _mean(values: list[float]) -> float:
    return sum(values) / len(values)


def _reports(f: Files) -> dict[tuple[str, str], dict[int, dict]]:
    """``{(task, model): {seed: report}}`` from ``runs/<task>/<model>/seed<k>.json``."""
    out: dict[tuple[str, str], dict[int, dict]] = {}
    for path in sorted((f.root / RUNS).glob("*/*/seed*.json")):
        report = f.json(path.relative_to(f.root).as_posix())
        out.setdefault((path.parent.parent.name, path.parent.name), {})[report["seed"]] = report
    return {key: dict(sorted(value.items())) for key, value in out.items()}


def _returns(reports: dict[int, dict]) -> list[float]:
    return [_mean(r["eval_returns"]) for r in reports.values()]


def _record_rows(f: Files) -> dict[str, list[str]]:
    rows = {}
    for (task, model), reports in _reports(f).items():
        returns = _returns(reports)
        cost = [r["planning_seconds_per_step"] for r in reports.values()]
        steps = "/".join(str(s) for s in sorted({r["real_steps"] for r in reports.values()}))
        random = [
            e["return"]
            for r in reports.values()
            for e in r["train_episodes"]
            if e["real_steps"] <= r["config"]["random_steps"]
        ]
        rows[f"{task} / {model}"] = [
            str(len(reports)),
            steps,
            f"{_mean(returns):.1f}",
            f"{min(returns):.1f} to {max(returns):.1f}",
            ", ".join(f"{seed}: {value:.1f}" for seed, value in zip(reports, returns)),
            f"{_mean(cost):.3f} ({min(cost):.3f}-{max(cost):.3f})",
            f"{_mean(random):.1f}",
        ]
    return rows


def _pipelines_rows(f: Files) -> dict[str, list[object]]:
    reports = _reports(f)
    rows = {}
    for task, name in TASK_NAMES.items():
        cells: list[object] = []
        for model in ("cvae", "ensemble"):
            returns = _returns(reports[(task, model)])
            cells.append(f"{_mean(returns):.1f} ({min(returns):.1f} to {max(returns):.1f})")
        rows[name] = [*cells, GIVEN]
    return rows


def declared() -> list[Table]:
    """The two planning tables."""
    source = "results/planning_mpc/runs/<task>/<model>/seed<k>.json"
    return [
        Table(
            RECORD,
            "| task | world model | seeds | real steps | return, mean | min-max | per seed "
            "| planning s per real step (min-max) | random episodes, mean return |",
            _record_rows,
            source,
            key_columns=2,
        ),
        Table(
            PIPELINES,
            "| task | CVAE world model | ensemble world model | random steps' episodes |",
            _pipelines_rows,
            source,
            why="'about' a rounded value of the record's last column, which is recomputed there",
        ),
    ]


def scopes() -> list[Scope]:
    """Every number of the two tables must be declared."""
    return [
        Scope(RECORD, sections=("Results",), kinds=("tables",)),
        Scope(PIPELINES, sections=("Planning results",), kinds=("tables",)),
    ]
