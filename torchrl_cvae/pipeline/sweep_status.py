"""Which runs of a sweep are done, running, failed or killed, and how far each got.

    torchrl-cvae-sweep-status                   # every run folder under runs/
    torchrl-cvae-sweep-status runs/sweeps/<time> # the runs of one multirun
    torchrl-cvae-sweep-status results/paper150/inverted_pendulum results/paper150/reacher

A run folder is one with a ``status.json`` (written by the training pipeline: running, finished or
failed, with the error). A run whose status says ``running`` but whose process is gone (same host,
pid not alive) is shown as ``killed``: re-launch the sweep with ``resume=auto`` to continue it. The
env steps and the last evaluation come from ``metrics.csv``, which is newer than the status between
two checkpoints.

A multirun prints this table for its own runs when it ends (:class:`SweepStatusCallback`, set in
``conf/cvae_mbpo.yaml``), and exits non-zero if any run failed: each job leaves ``job.json``
(its run folder, and the error that stopped it before the run could record one: a config error,
a refused run folder) in its Hydra job folder.
"""

from __future__ import annotations

import argparse
import csv
import glob
import json
import os
import socket
import sys
from dataclasses import dataclass
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from omegaconf import DictConfig
from torchrl_cvae.pipeline.run_dir import RunFiles, read_status
from torchrl_cvae.pipeline.run_owner import process_alive

JOB_FILE = "job.json"


@dataclass
class RunRow:
    run_dir: str
    state: str  # running | finished | failed | killed | unknown
    algorithm: str = "?"
    task: str = "?"
    seed: Any = "?"
    env_steps: int = 0
    total_frames: int | None = None
    eval_return: float | None = None
    error: str = ""


def _last_row(path: str) -> dict[str, str] | None:
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError:
        return None
    return rows[-1] if rows else None


def run_row(run_dir: str) -> RunRow:
    """The state of one run folder, from its ``status.json`` and ``metrics.csv``."""
    files = RunFiles(run_dir)
    status = read_status(files.status)
    if status is None:
        return RunRow(run_dir, "unknown", error="no readable status.json")
    state = status.get("state", "unknown")
    if state == "running" and status.get("host") == socket.gethostname():
        if not process_alive(int(status.get("pid", -1))):
            state = "killed"
    row = RunRow(
        run_dir,
        state,
        algorithm=status.get("algorithm", "?"),
        task=status.get("task", "?"),
        seed=status.get("seed", "?"),
        env_steps=int(status.get("env_steps", 0)),
        total_frames=status.get("total_frames"),
        error=status.get("error", ""),
    )
    last = _last_row(files.metrics)
    if last is not None:
        row.env_steps = max(row.env_steps, int(float(last["env_steps"])))
        row.eval_return = float(last["eval/return_mean"])
    return row


def find_runs(path: str) -> list[str]:
    """Run folders under ``path`` (``path`` itself if it is one), sorted."""
    if os.path.isfile(os.path.join(path, "status.json")):
        return [path]
    found = glob.glob(os.path.join(path, "**", "status.json"), recursive=True)
    return sorted(os.path.dirname(p) for p in found)


def sweep_rows(sweep_dir: str) -> list[RunRow]:
    """The rows of one multirun, from the ``job.json`` of each of its Hydra job folders."""
    rows = []
    job_files = glob.glob(os.path.join(sweep_dir, "*", JOB_FILE))
    by_number = lambda path: int(os.path.basename(os.path.dirname(path)))  # noqa: E731  job 10 after 9
    for job_file in sorted(job_files, key=by_number):
        with open(job_file) as f:
            job = json.load(f)
        for run_dir in job.get("run_dirs", [job.get("run_dir", "?")]):
            if job.get("error"):  # stopped before its run folder could say so
                rows.append(RunRow(run_dir, "failed", error=job["error"]))
            else:
                rows.append(run_row(run_dir))
    return rows


def rows_of(path: str) -> list[RunRow]:
    """A multirun's folder (it has ``multirun.yaml``) or any folder holding run folders."""
    if os.path.isfile(os.path.join(path, "multirun.yaml")):
        return sweep_rows(path)
    return [run_row(run_dir) for run_dir in find_runs(path)]


def format_table(rows: list[RunRow]) -> str:
    header = ("run_dir", "algorithm", "task", "seed", "state", "env_steps", "eval_return", "error")
    lines = [header]
    for r in rows:
        progress = f"{r.env_steps}/{r.total_frames}" if r.total_frames else str(r.env_steps)
        ret = "" if r.eval_return is None else f"{r.eval_return:.1f}"
        lines.append((r.run_dir, r.algorithm, r.task, str(r.seed), r.state, progress, ret, r.error))
    widths = [max(len(line[i]) for line in lines) for i in range(len(header) - 1)]
    out = [
        "  ".join(c.ljust(w) for c, w in zip(line[:-1], widths)) + "  " + line[-1] for line in lines
    ]
    counts = {}
    for r in rows:
        counts[r.state] = counts.get(r.state, 0) + 1
    out.append(", ".join(f"{n} {s}" for s, n in sorted(counts.items())) or "no runs found")
    return "\n".join(line.rstrip() for line in out)


def write_job_file(run_dir: str | list[str], error: str | None = None) -> None:
    """In a multirun, record this job's run folder (or folders: seeds stacked in one job) for
    the sweep's table, with the error that stopped it before the run could record one (a config
    error, a refused run folder)."""
    run_dirs = [run_dir] if isinstance(run_dir, str) else list(run_dir)
    job_dir = HydraConfig.get().runtime.output_dir
    with open(os.path.join(job_dir, JOB_FILE), "w") as f:
        json.dump({"run_dir": run_dirs[0], "run_dirs": run_dirs, "error": error}, f)


class SweepStatusCallback(Callback):
    """Prints the sweep's table when a multirun ends; exits 1 if any of its runs failed. The table
    is of this launch's jobs, also when a re-launch reuses the sweep folder."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        # A re-launch into the same sweep folder: its table is of this launch's jobs only.
        for stale in glob.glob(os.path.join(str(config.hydra.sweep.dir), "*", JOB_FILE)):
            os.remove(stale)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        rows = sweep_rows(str(config.hydra.sweep.dir))
        print(format_table(rows), flush=True)
        if any(r.state == "failed" for r in rows):
            sys.exit(1)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="*", default=["runs"], help="sweep or run folders")
    args = parser.parse_args(argv)
    rows = [row for path in args.paths for row in rows_of(path)]
    print(format_table(rows))


if __name__ == "__main__":
    main()
