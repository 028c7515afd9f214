"""The results tables of the algorithm pages (``docs/algorithms/``)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from torchrl_cvae.analysis.results_numbers import Files, Quote, Table, f1, integer, steps
from torchrl_cvae.analysis.results_numbers.declared.common import (
    INDEX,
    MODEL_FREE,
    SIX,
    at,
    first_reaching,
    ip,
    n_seeds,
    reacher,
    swimmer,
    threshold,
    value_range,
    whole_seconds,
)
from torchrl_cvae.analysis.results_numbers.declared.ten_seeds import TEN, ten

ALGORITHMS = "docs/algorithms"
TASKS = (("InvertedPendulum", ip), ("Reacher", reacher), ("Swimmer", swimmer))
#: The algorithm pages' row of the ten-seed InvertedPendulum experiment (its algorithms only).
TEN_SEEDS = "InvertedPendulum, 10 seeds"


def _end(runs: pd.DataFrame, algorithm: str) -> int:
    """The last env step that every seed of ``algorithm`` reached."""
    return int(runs[runs.algorithm == algorithm].groupby("seed").env_steps.max().min())


def _end_return(runs, algorithm, task) -> str:
    """The final return as the algorithm pages write it (and, on InvertedPendulum, the steps to
    its threshold)."""
    pendulum = task.startswith("InvertedPendulum")
    step = 5000 if pendulum else _end(runs, algorithm)
    values = at(runs, algorithm, step)
    if values.min() == values.max():
        text = f"{f1(values.max())} on every seed"
    else:
        text = f"{f1(values.mean())} ({f1(values.min())} to {f1(values.max())})"
    if not pendulum:
        return text
    bar = integer(threshold("inverted_pendulum"))
    firsts = list(first_reaching(runs, algorithm, threshold("inverted_pendulum")).values())
    reached = [v for v in firsts if math.isfinite(v)]
    if len(reached) == len(firsts):
        return f"{text}; {bar} reached after {steps(np.mean(reached))} env steps on average"
    if not reached:
        return f"{text}; {bar} reached on no seed"
    at_steps = ", ".join(steps(v) for v in reached)
    return f"{text}; {bar} reached on {len(reached)} seed of {len(firsts)} (at {at_steps})"


def _algorithm_table(algorithm: str) -> Table:
    def rows(f):
        out = {}
        tasks = (*TASKS, (TEN_SEEDS, ten)) if algorithm in TEN else TASKS
        for task, runs in tasks:
            r = runs(f)
            if algorithm not in set(r.algorithm):
                continue
            step = 5000 if task.startswith("InvertedPendulum") else _end(r, algorithm)
            out[task] = [
                steps(step),
                _end_return(r, algorithm, task),
                integer(n_seeds(r, algorithm)),
                "",
            ]
        return out

    return Table(
        f"{ALGORITHMS}/{algorithm}.md",
        "| task | env steps | evaluation return | seeds | page |",
        rows,
        "the claim experiments' runs (metrics.csv)",
    )


def _glance(f: Files) -> dict[str, list[str]]:
    out = {}
    for a in SIX:
        cells = []
        for task, runs in TASKS:
            r = runs(f)
            if a not in set(r.algorithm):
                cells.append("not run")
                continue
            step = 5000 if task == "InvertedPendulum" else _end(r, a)
            values, n = at(r, a, step), n_seeds(r, a)
            if values.min() == values.max():
                cells.append(f"{f1(values.mean())} ({n} seeds)")
            else:
                lo, hi = f1(values.min()), f1(values.max())
                cells.append(f"{f1(values.mean())} ({lo} to {hi}; {n} seeds)")
        out[a] = cells
    return out


def _wall_times(runs: pd.DataFrame, algorithms) -> list[float]:
    r = runs[runs.algorithm.isin(algorithms)]
    return list(r.groupby(["algorithm", "seed"]).wall_time.max())


def declared() -> list:
    model_based = ("cvae_mbpo", "cvae_no_adapt", "mbpo")
    return [
        *(_algorithm_table(a) for a in SIX),
        Table(
            f"{ALGORITHMS}/index.md",
            "| algorithm | InvertedPendulum | Reacher | Swimmer |",
            _glance,
            "the claim experiments' runs (metrics.csv)",
        ),
        Quote(
            f"{ALGORITHMS}/ampo.md",
            "AMPO's runs cost the most wall time: 2,391–3,464 s per InvertedPendulum run, against "
            "705–1,150 s for the other model-based methods",
            lambda f: [
                *value_range(_wall_times(ip(f), ("ampo",)), whole_seconds),
                *value_range(_wall_times(ip(f), model_based), whole_seconds),
            ],
            source="wall_time of the InvertedPendulum runs' metrics.csv",
        ),
        Quote(
            INDEX,
            "A model-based InvertedPendulum run took 705–1,150 s (`wall_time`; AMPO 2,391–3,464 s, "
            "with more runs sharing the cores), SAC and DDPG 86–228 s.",
            lambda f: [
                *value_range(_wall_times(ip(f), model_based), whole_seconds),
                *value_range(_wall_times(ip(f), ("ampo",)), whole_seconds),
                *value_range(_wall_times(ip(f), MODEL_FREE), whole_seconds),
            ],
            source="wall_time of the InvertedPendulum runs' metrics.csv",
        ),
    ]
