"""Seconds per real env step of a finished run, split by phase, from its metrics.csv.

python -m torchrl_cvae.analysis.phase_times runs/inverted_pendulum/cvae_mbpo/seed0/metrics.csv
"""

from __future__ import annotations

import argparse

import pandas as pd


def main(argv: list[str] | None = None) -> None:
    """Print the run's seconds per env step, in all and per phase."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv")
    args = parser.parse_args(argv)
    frame = pd.read_csv(args.csv)
    phases = [c.removeprefix("time/") for c in frame.columns if c.startswith("time/")]
    steps = int(frame["env_steps"].iloc[-1])
    wall = float(frame["wall_time"].iloc[-1])
    print(
        f"{args.csv}: {steps} env steps, {wall:.1f} s wall time, {wall / steps * 1000:.1f} ms per env step"
    )
    for phase in phases:
        seconds = float(frame[f"time/{phase}"].sum())
        print(
            f"  {phase:12s} {seconds:8.1f} s  {seconds / steps * 1000:7.2f} ms/step  {seconds / wall:6.1%}"
        )
    other = wall - sum(float(frame[f"time/{p}"].sum()) for p in phases)
    print(
        f"  {'other':12s} {other:8.1f} s  {other / steps * 1000:7.2f} ms/step  {other / wall:6.1%}"
    )


if __name__ == "__main__":
    main()
