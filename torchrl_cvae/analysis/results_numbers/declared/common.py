"""The pages, the experiment folders and the queries of the runs that several sections share."""

from __future__ import annotations

import math

import pandas as pd
from scipy import stats

from torchrl_cvae.analysis.aggregate import DEFAULT_THRESHOLDS, normalized_scores
from torchrl_cvae.analysis.results_numbers import Files, f1, f2, steps

CLAIM_A = "docs/results/claim-a.md"
CLAIM_C = "docs/results/claim-c.md"
CLAIM_D = "docs/results/claim-d.md"
CLAIM_E = "docs/results/claim-e.md"
INDEX = "docs/results/index.md"
BEYOND = "docs/beyond-the-paper.md"
README = "README.md"

IP = "results/paper150_inverted_pendulum"
RE = "results/paper150_reacher"
SW = "results/swimmer_adaptation"
GATING = "results/gating"
CALIBRATION = "results/calibration"
#: The six algorithms of the two claim experiments. The Reacher folder also holds the MBPO
#: seed-4 reruns (``mbpo_esfix*``), which no table of the claim pages includes.
SIX = ("cvae_mbpo", "cvae_no_adapt", "mbpo", "ampo", "sac", "ddpg")
MODEL_BASED = ("cvae_mbpo", "cvae_no_adapt", "mbpo", "ampo")
MODEL_FREE = ("sac", "ddpg")


def ip(f: Files) -> pd.DataFrame:
    """The InvertedPendulum runs of the six algorithms."""
    return f.runs(*(f"{IP}/runs/{a}" for a in SIX))


def reacher(f: Files) -> pd.DataFrame:
    """The Reacher runs of the six algorithms (not the MBPO reruns)."""
    return f.runs(*(f"{RE}/runs/{a}" for a in SIX))


def swimmer(f: Files) -> pd.DataFrame:
    """The Swimmer runs (``cvae_mbpo``, ``cvae_no_adapt``)."""
    return f.runs(f"{SW}/runs")


def both(f: Files) -> pd.DataFrame:
    """InvertedPendulum and Reacher together (the cross-task IQM)."""
    return pd.concat([ip(f), reacher(f)], ignore_index=True)


def at(runs: pd.DataFrame, algorithm: str, step: int) -> pd.Series:
    """The return of each seed of ``algorithm`` at ``step`` (seeds that reached it)."""
    rows = runs[(runs.algorithm == algorithm) & (runs.env_steps == step)]
    return rows.set_index("seed")["return"].sort_index()


def n_seeds(runs: pd.DataFrame, algorithm: str) -> int:
    """How many seeds ``algorithm`` has."""
    return runs[runs.algorithm == algorithm].seed.nunique()


def mean_range(runs: pd.DataFrame, algorithm: str, step: int, fmt=f1) -> str:
    """``mean (min to max)`` over the seeds at ``step``; empty if no seed reached it."""
    values = at(runs, algorithm, step)
    if values.empty:
        return ""
    return f"{fmt(values.mean())} ({fmt(values.min())} to {fmt(values.max())})"


def mean_at(runs: pd.DataFrame, algorithm: str, step: int, fmt=f1) -> str:
    """The mean over seeds at ``step``; empty if no seed reached it."""
    values = at(runs, algorithm, step)
    return "" if values.empty else fmt(values.mean())


def first_reaching(runs: pd.DataFrame, algorithm: str, threshold: float) -> dict[int, float]:
    """Each seed's first evaluation step with return >= ``threshold`` (``inf``: never)."""
    out = {}
    for seed, run in runs[runs.algorithm == algorithm].groupby("seed"):
        hit = run[run["return"] >= threshold].env_steps
        out[int(seed)] = float(hit.min()) if len(hit) else math.inf
    return out


def threshold(task: str) -> float:
    """The aggregate's threshold for "solved"."""
    return DEFAULT_THRESHOLDS[task]


def iqm(f: Files, runs: pd.DataFrame, aggregate: str, algorithm: str, fraction: float = 1.0):
    """(IQM, low, high): the IQM recomputed from the raw returns (min-max normalised over the
    runs at that step, as :func:`aggregate.normalized_scores`), the bootstrap interval read from
    ``aggregate/iqm.csv``; raises if the file's IQM differs from the recomputed one."""
    scores, at_steps, _ = f.cached(
        ("normalized_scores", id(runs), fraction), lambda: normalized_scores(runs, fraction)
    )
    point = float(stats.trim_mean(scores[algorithm].reshape(-1), 0.25))
    label = " ".join(f"{t}:{s}" for t, s in at_steps.items())
    table = f.csv(f"{aggregate}/iqm.csv")
    row = table[(table.at_steps == label) & (table.algorithm == algorithm)]
    if len(row) != 1:
        raise ValueError(f"{aggregate}/iqm.csv has no row {label} {algorithm}")
    row = row.iloc[0]
    if not math.isclose(row.iqm, point, abs_tol=1e-9):
        raise ValueError(f"{aggregate}/iqm.csv says IQM {row.iqm}, the raw returns {point}")
    return point, float(row.ci_low), float(row.ci_high)


def iqm_text(*args, **kwargs) -> str:
    """``IQM [low, high]`` at two decimals."""
    point, low, high = iqm(*args, **kwargs)
    return f"{f2(point)} [{f2(low)}, {f2(high)}]"


def iqm_parts(*args, **kwargs) -> list[str]:
    """IQM, low, high at two decimals (the numbers of an ``IQM [low, high]`` text)."""
    return [f2(x) for x in iqm(*args, **kwargs)]


def iqm_step(runs: pd.DataFrame, fraction: float) -> str:
    """The env step at which :func:`iqm` reads the runs at ``fraction`` (one task)."""
    (step,) = normalized_scores(runs, fraction)[1].values()
    return steps(step)


def value_range(values, fmt=f2) -> list[str]:
    values = list(values)
    return [fmt(min(values)), fmt(max(values))]


def whole_seconds(x: float) -> str:
    return f"{round(x):,}"


def intervals_overlap(a: tuple, b: tuple) -> bool:
    return a[1] <= b[2] and b[1] <= a[2]


def random_frames(f: Files, runs: pd.DataFrame) -> int:
    (value,) = {f.config(d, "task.init_random_frames") for d in runs.run_dir.unique()}
    return int(value)
