"""Learning curves of several seeds: mean eval return with the min–max range shaded (paper Fig. 9-11).

    python -m torchrl_cvae.analysis.plot_learning_curves results/inverted_pendulum/cvae_mbpo \
        --out results/inverted_pendulum_cvae_mbpo.png [--threshold 140]

Reads ``<dir>/seed*/metrics.csv``, prints a per-seed and mean summary (the first env step at which
the mean eval return reaches ``--threshold``), writes the PNG and ``<out stem>_summary.json`` beside it.
"""

from __future__ import annotations

import argparse
import glob
import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402
from torchrl_cvae.analysis.figure_files import seeds_label  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", nargs="+", help="folders holding seed*/metrics.csv")
    parser.add_argument("--out", required=True, help="PNG path")
    parser.add_argument("--threshold", type=float, default=None)
    parser.add_argument("--title", default=None)
    args = parser.parse_args(argv)

    fig, ax = plt.subplots(figsize=(6, 4))
    summary = {}
    for run_dir in args.run_dirs:
        paths = sorted(glob.glob(os.path.join(run_dir, "seed*", "metrics.csv")))
        if not paths:
            parser.error(f"no seed*/metrics.csv under {run_dir}")
        frames = {os.path.basename(os.path.dirname(p)): pd.read_csv(p) for p in paths}
        table = pd.concat(
            {seed: f.set_index("env_steps")["eval/return_mean"] for seed, f in frames.items()},
            axis=1,
        ).dropna()
        mean, low, high = table.mean(axis=1), table.min(axis=1), table.max(axis=1)
        label = os.path.relpath(run_dir)
        ax.plot(mean.index, mean.values, label=f"{label} ({seeds_label(len(frames))})")
        ax.fill_between(mean.index, low.values, high.values, alpha=0.25)
        entry = dict(
            seeds=list(frames),
            env_steps=mean.index.tolist(),
            mean=mean.round(3).tolist(),
            min=low.tolist(),
            max=high.tolist(),
            wall_time_s={s: float(f["wall_time"].iloc[-1]) for s, f in frames.items()},
            final_mean=float(mean.iloc[-1]),
        )
        if args.threshold is not None:
            reached = mean[mean >= args.threshold]
            entry["first_env_steps_mean_reaches_threshold"] = (
                int(reached.index[0]) if len(reached) else None
            )
            entry["per_seed_first_env_steps"] = {
                s: (
                    int(f.loc[f["eval/return_mean"] >= args.threshold, "env_steps"].iloc[0])
                    if (f["eval/return_mean"] >= args.threshold).any()
                    else None
                )
                for s, f in frames.items()
            }
        summary[label] = entry
    if args.threshold is not None:
        ax.axhline(args.threshold, color="gray", linestyle="--", linewidth=1)
    ax.set_xlabel("real env steps")
    ax.set_ylabel("eval return (deterministic, mean of episodes)")
    ax.set_title(args.title or "eval return: mean over seeds, min–max shaded")
    ax.legend(fontsize=8)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    fig.savefig(args.out, dpi=120)
    with open(os.path.splitext(args.out)[0] + "_summary.json", "w") as f:
        json.dump(summary, f, indent=2)
    print(
        json.dumps(
            {
                k: {kk: v for kk, v in e.items() if kk not in ("env_steps", "mean", "min", "max")}
                for k, e in summary.items()
            },
            indent=2,
        )
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
