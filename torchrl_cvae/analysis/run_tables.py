"""What each run cost and what it ran on: the ``costs.csv`` and ``provenance.csv`` tables of
:mod:`~torchrl_cvae.analysis.aggregate`, from the runs that
:func:`~torchrl_cvae.analysis.aggregate.load_runs` reads (with :data:`COST_COLUMNS` among its
``columns`` for :func:`run_costs`).
"""

from __future__ import annotations

import os

import pandas as pd

from torchrl_cvae.pipeline.provenance import read_provenance

__all__ = ["COST_COLUMNS", "run_costs", "run_provenance"]

#: The CSV columns :func:`run_costs` reads (NaN where a run has none: a model-free run has no
#: rollouts, an ungated one no kept share before the gates existed).
COST_COLUMNS = {
    "wall_time": "wall_time",
    "rollout_seconds": "time/rollout",
    "kept_share": "model/rollout_kept_share",
    "mean_length": "model/rollout_mean_length",
}


def run_costs(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (task, algorithm), up to the last env step that all its seeds reached: the wall time
    in seconds (mean, min, max over seeds), the seconds spent in model rollouts (mean), and the
    share of model transitions a rollout gate kept and the mean kept branch length, averaged over
    each run's rows and then over seeds (NaN without rollouts)."""
    out = []
    for (task, algorithm), pair in runs.groupby(["task", "algorithm"]):
        step = min(int(run.env_steps.max()) for _, run in pair.groupby("seed"))
        per_seed = pair[pair.env_steps <= step].groupby("seed")
        wall = per_seed[COST_COLUMNS["wall_time"]].max()  # the CSV's wall time is cumulative
        out.append(
            dict(
                task=task,
                algorithm=algorithm,
                seeds=len(wall),
                env_steps=step,
                wall_time_mean=wall.mean(),
                wall_time_min=wall.min(),
                wall_time_max=wall.max(),
                rollout_seconds_mean=per_seed[COST_COLUMNS["rollout_seconds"]]
                .sum(min_count=1)
                .mean(),
                kept_share_mean=per_seed[COST_COLUMNS["kept_share"]].mean().mean(),
                mean_length_mean=per_seed[COST_COLUMNS["mean_length"]].mean().mean(),
            )
        )
    return pd.DataFrame(out)


def run_provenance(runs: pd.DataFrame) -> pd.DataFrame:
    """Per run: its starts and resumes, the commits they ran (short, in order, ``+dirty`` where
    the code differed), the CPU instruction sets they ran on (in order; ``not recorded`` for a
    record older than the field), and the torch and torchrl versions of its last start."""

    def code(record: dict) -> str:
        commit = record.get("commit")
        return "unknown" if commit is None else commit[:7] + ("+dirty" if record["dirty"] else "")

    out = []
    for (task, algorithm, seed), run in runs.groupby(["task", "algorithm", "seed"]):
        records = read_provenance(os.path.join(run.run_dir.iloc[0], "provenance.jsonl"))
        versions = records[-1]["versions"] if records else {}
        out.append(
            dict(
                task=task,
                algorithm=algorithm,
                seed=seed,
                starts=len(records),
                commits=" ".join(dict.fromkeys(map(code, records))) or "not recorded",
                cpu=" ".join(
                    dict.fromkeys(r.get("cpu_capability", "not recorded") for r in records)
                )
                or "not recorded",
                torch=versions.get("torch"),
                torchrl=versions.get("torchrl"),
            )
        )
    return pd.DataFrame(out)
