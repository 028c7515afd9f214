"""The prior-distillation KL over training (the paper's Fig. 11b), from the runs' CSVs.

    python -m torchrl_cvae.analysis.plot_prior_kl results/paper150 --out results/paper150/figures

Plots ``model/distill_holdout_prior_kl``: the hold-out KL(q(z|s,a,Δs,r) || p(z|s,a)) after each
model round's distillation phase (eq. 8), the difference between the prior and the encoder that
the paper plots. (After the round's NLL fine-tuning, eq. 9, the prior drifts from the encoder and
this KL grows by orders of magnitude, which is why the CSV's ``model/holdout_prior_kl`` is not
the figure's quantity: README, "What a CVAE round does".) One figure per task, one line per CVAE
algorithm (mean over seeds, min-max band), ``prior_kl_<task>.png`` and ``.pdf``, and
``prior_kl_<task>.json``: the command and, per algorithm, the range of the mean over seeds and
each seed's last value.
"""

from __future__ import annotations

import argparse
import os

import pandas as pd
from torchrl_cvae.analysis.aggregate import load_runs
from torchrl_cvae.analysis.curve_figures import plot_curves
from torchrl_cvae.analysis.figure_files import write_summary

COLUMN = "model/distill_holdout_prior_kl"


def kl_summary(of_task: pd.DataFrame) -> dict:
    """Per algorithm: the lowest and highest mean over seeds, and each seed's last value (and
    their mean)."""
    summary = {}
    for algorithm, pair in of_task.groupby("algorithm"):
        mean = pair.groupby("env_steps")[COLUMN].mean()
        last = pair.sort_values("env_steps").groupby("seed").last()
        summary[algorithm] = dict(
            mean_min=float(mean.min()),
            mean_max=float(mean.max()),
            last_mean=float(last[COLUMN].mean()),
            last={
                int(seed): dict(env_steps=int(row.env_steps), kl=float(row[COLUMN]))
                for seed, row in last.iterrows()
            },
        )
    return summary


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="+", help="folders holding run folders")
    parser.add_argument("--out", default=".")
    parser.add_argument("--seeds", type=int, nargs="*", default=None)
    args = parser.parse_args(argv)
    runs = load_runs(args.paths, args.seeds, columns=(COLUMN,)).dropna(subset=[COLUMN])
    if runs.empty:
        raise SystemExit(f"no run under {args.paths} has {COLUMN} (a CVAE algorithm's column)")
    os.makedirs(args.out, exist_ok=True)
    written = plot_curves(
        runs,
        args.out,
        baseline=None,
        value=COLUMN,
        ylabel="hold-out prior KL (nats)",
        prefix="prior_kl",
    )
    for task, of_task in runs.groupby("task"):
        path = os.path.join(args.out, f"prior_kl_{task}")
        write_summary(path, argv, column=COLUMN, algorithms=kl_summary(of_task))
        written.append(f"{path}.json")
    print(f"wrote {', '.join(written)}")


if __name__ == "__main__":
    main()
