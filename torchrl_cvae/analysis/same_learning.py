"""Whether two sets of runs of one task and algorithm learn the same: a two-sided test per seed.

    python -m torchrl_cvae.analysis.same_learning \
        results/paper150_bf16/runs/inverted_pendulum/cvae_mbpo \
        --against results/paper150_inverted_pendulum_10seeds/runs/cvae_mbpo \
        --steps-to 140 --mean-from 500 --out DIR
    python -m torchrl_cvae.analysis.same_learning results/paper150_bf16/runs/hopper/sac \
        --against results/paper150_hopper/runs/sac --mean-return-from 5250 --out DIR

A check that a change of how runs are made (their precision, stacking seeds) leaves what they
learn unchanged states its rule before its runs (``results/paper150_bf16/README.md``); this module
applies it to the runs' files, so that a page quotes the verdict rather than writes it.

* **The metric of a seed**, one of:
  * ``--steps-to T``: the env steps of its first evaluation whose mean return reaches ``T``; a run
    that never does, or that failed, counts as its budget plus one evaluation interval
    (:func:`~torchrl_cvae.analysis.decision_rules.ranked_steps`);
  * ``--mean-return-from S``: the mean of its evaluation returns from env step ``S`` on.
* **The test**: a two-sided Mann-Whitney U test (:func:`scipy.stats.mannwhitneyu`) of the runs
  against the other set, at :data:`~torchrl_cvae.analysis.decision_rules.ALPHA`. *changed* if it
  rejects, *no change found* otherwise (which does not show the two equal).
* **Beside it, not deciding**: each side's median, the mean return over the evaluations from
  ``--mean-from`` on, the return of the last evaluation, and the wall time of each run.

Only finished runs are read (a run still going stops the command with its folder named), and the
two sides must be one task and one algorithm, with one budget.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from scipy import stats

from torchrl_cvae.analysis.aggregate import load_runs
from torchrl_cvae.analysis.decision_rules import ALPHA, ranked_steps, steps_to_threshold
from torchrl_cvae.analysis.figure_files import command_of
from torchrl_cvae.pipeline.run_dir import read_status

__all__ = ["SameLearning", "main", "per_seed", "same_learning"]


@dataclass
class SameLearning:
    """The outcome of one check: the metric per seed of each side, the test and the verdict."""

    task: str
    algorithm: str
    metric: str
    runs: dict[int, float]
    against: dict[int, float]
    median_runs: float
    median_against: float
    p: float  # two-sided
    verdict: str  # "changed" | "no change found"
    beside: dict


def _one_run_set(runs: pd.DataFrame, name: str) -> tuple[str, str]:
    keys = sorted({(t, a) for t, a in zip(runs.task, runs.algorithm)})
    if len(keys) != 1:
        raise SystemExit(f"{name}: the runs are of more than one task and algorithm: {keys}")
    return keys[0]


def per_seed(runs: pd.DataFrame, steps_to: float | None, mean_return_from: int | None) -> dict:
    """Seed -> the rule's metric of its run (one task and algorithm): steps to ``steps_to``, or the
    mean evaluation return from env step ``mean_return_from`` on. A run that has not finished is
    an error, and so is a failed one under the mean return (part of a run against whole ones)."""
    table = steps_to_threshold(runs, steps_to if steps_to is not None else np.inf)  # finished?
    if steps_to is not None:
        budgets = sorted(set(table.budget))
        if len(budgets) != 1:
            raise SystemExit(f"the runs ran to different budgets {budgets}: compare one budget")
        values = ranked_steps(table, budgets[0])
        return {int(seed): float(v) for (_, seed), v in zip(table.index, values)}
    failed = sorted(
        run.run_dir.iloc[0]
        for _, run in runs.groupby("seed")
        if (read_status(os.path.join(run.run_dir.iloc[0], "status.json")) or {}).get("state")
        == "failed"
    )
    if failed:
        raise SystemExit("failed runs have no mean return to compare: " + ", ".join(failed))
    later = runs[runs.env_steps >= mean_return_from]
    return {int(seed): float(run["return"].mean()) for seed, run in later.groupby("seed")}


def _beside(runs: pd.DataFrame, mean_from: int | None) -> dict:
    by_seed = runs.sort_values("env_steps").groupby("seed")
    out = {
        "last_return": {int(s): float(r["return"].iloc[-1]) for s, r in by_seed},
        "wall_time": {  # None without the column
            int(s): float(t.iloc[-1]) if "wall_time" in r and len(t := r.wall_time.dropna())
            else None
            for s, r in by_seed
        },
    }
    if mean_from is not None:
        later = runs[runs.env_steps >= mean_from]
        out[f"mean_return_from_{mean_from}"] = float(later.groupby("seed")["return"].mean().mean())
    return out


def same_learning(
    runs: pd.DataFrame,
    against: pd.DataFrame,
    steps_to: float | None = None,
    mean_return_from: int | None = None,
    mean_from: int | None = None,
) -> SameLearning:
    """The check of ``runs`` against ``against`` (each :func:`load_runs` of one task and
    algorithm, with a ``wall_time`` column), by one metric: ``steps_to`` or ``mean_return_from``.
    """
    if (steps_to is None) == (mean_return_from is None):
        raise ValueError("give one metric: steps_to or mean_return_from")
    key = _one_run_set(runs, "runs")
    if _one_run_set(against, "against") != key:
        raise SystemExit(f"the two sides differ: {key} against {_one_run_set(against, 'against')}")
    x = per_seed(runs, steps_to, mean_return_from)
    y = per_seed(against, steps_to, mean_return_from)
    test = stats.mannwhitneyu(list(x.values()), list(y.values()), alternative="two-sided")
    p = float(test.pvalue)
    metric = f"steps to {steps_to:g}" if steps_to is not None else (
        f"mean return from {mean_return_from}"
    )
    return SameLearning(
        task=key[0],
        algorithm=key[1],
        metric=metric,
        runs=x,
        against=y,
        median_runs=float(np.median(list(x.values()))),
        median_against=float(np.median(list(y.values()))),
        p=p,
        verdict="changed" if p <= ALPHA else "no change found",
        beside={"runs": _beside(runs, mean_from), "against": _beside(against, mean_from)},
    )


def markdown(check: SameLearning, labels: Sequence[str]) -> str:
    """The check as a short markdown table and its verdict."""

    def cells(values: dict[int, float]) -> str:
        return " ".join(f"{seed}:{v:g}" for seed, v in sorted(values.items()))

    lines = [
        f"{check.task}, `{check.algorithm}`: {check.metric}, two-sided Mann-Whitney U at "
        f"α = {ALPHA}",
        "",
        "| side | seeds | median | per seed |",
        "| --- | --- | --- | --- |",
        f"| {labels[0]} | {len(check.runs)} | {check.median_runs:g} | {cells(check.runs)} |",
        f"| {labels[1]} | {len(check.against)} | {check.median_against:g} | "
        f"{cells(check.against)} |",
        "",
        f"p = {check.p:.3g}: **{check.verdict}**",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description="Whether two sets of runs of one task and algorithm learn the same."
    )
    parser.add_argument("runs", nargs="+", help="run folders of the changed runs")
    parser.add_argument("--against", nargs="+", required=True, help="run folders to compare")
    metric = parser.add_mutually_exclusive_group(required=True)
    metric.add_argument("--steps-to", type=float, help="metric: env steps to this return")
    metric.add_argument("--mean-return-from", type=int, help="metric: mean return from this step")
    parser.add_argument("--mean-from", type=int, help="beside: mean return from this env step")
    parser.add_argument("--labels", nargs=2, default=("runs", "against"))
    parser.add_argument("--out", help="folder for same_learning.md and .json")
    args = parser.parse_args(argv)
    load = lambda paths: load_runs(paths, columns=("wall_time",))  # noqa: E731
    check = same_learning(
        load(args.runs), load(args.against), args.steps_to, args.mean_return_from, args.mean_from
    )
    text = markdown(check, args.labels)
    print(text, end="")
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        stem = os.path.join(args.out, "same_learning")
        with open(f"{stem}.md", "w") as f:
            f.write(f"```bash\n{command_of(argv)}\n```\n\n{text}")
        record = {"command": command_of(argv), "alpha": ALPHA, "labels": list(args.labels)}
        with open(f"{stem}.json", "w") as f:
            json.dump({**record, **asdict(check)}, f, indent=1)


if __name__ == "__main__":
    main()
