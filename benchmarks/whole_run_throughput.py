"""Whole training runs: seed-env-steps/s per core, fp32 and bf16, S seeds in a process. Not a test.

Issue 21's benchmark. Each cell is a real training run of the pipeline (``python -m
torchrl_cvae.pipeline``), timed over a window of its env steps from the ``wall_time`` column of
its ``metrics.csv``:

    today           seeds=null, fp32: one seed per process (the pipeline as the sweeps run it)
    <precision>/S   seeds=[...] of S seeds in one process, precision=fp32 or bf16 (autocast)

(``today`` and fp32 with S = 1 run the same code, the loop of one lane: their difference is the
noise of the machine.)

Every cell runs as ``--processes`` processes side by side, 1 torch thread each (process p runs
seed p, or seeds p*S to p*S+S-1), as our sweeps share the cores; a process' rate is S x (window
env steps) / (the window's wall time, first lane's start to last lane's end), and a cell's rate
per core is the mean over its processes. Seeds differ in what they cost beside the updates
(evaluation episodes run longer as a policy improves, model training stops at other epochs), so
each cell also reports its SAC phase's milliseconds per update, which the seed does not change.
Ratios are to ``today`` of the same task and algorithm, in this one run.
``--random-frames`` replaces the task's uniform-random phase (Hopper's is 5,000), so that the
window falls in the learning phase; the window should start after the first update so that the
compilation of the updates (``compile=true``) is outside it. The phase split of the window comes
from the ``time/*`` columns. Window ends are evaluation rows (multiples of ``eval_every``, 250).

``--mbrl-window`` adds the window of issue 21's side-by-side measurement against mbrl-lib's MBPO:
InvertedPendulum with Gymnasium's 1,000-step episodes (``preset=standard``), G = 10, env steps
501-2,000 (rows 500 to 2,000), for ``today`` and the stacked S of ``--mbrl-seeds``; reported as
milliseconds per env step and seed, with and without evaluation.

    python benchmarks/whole_run_throughput.py [--cells inverted_pendulum/cvae_mbpo ...]
        [--seeds 1 2 5 10] [--bf16-seeds 1 2 5 10] [--bf16-cells ...] [--window 750 1000]
        [--random-frames 500]
        [--processes 2] [--mbrl-window] [--mbrl-seeds 5]
        [--out benchmarks/results/whole_run_throughput.json]
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
from pathlib import Path

from torchrl_cvae.analysis.report import command_line, machine_info, write_json

CELLS = ["inverted_pendulum/cvae_mbpo", "inverted_pendulum/mbpo", "hopper/cvae_mbpo"]


def run_command(
    task: str, algorithm: str, precision: str, seeds: list[int] | None, process: int, end: int,
    run_dir: Path, extra: list[str],
) -> list[str]:
    """The pipeline's command line of one process of a cell."""
    command = [
        sys.executable, "-m", "torchrl_cvae.pipeline",
        f"task={task}", f"algorithm={algorithm}", f"precision={precision}",
        f"total_frames={end}", "threads=1", "progress=false",
    ]
    if seeds is None:  # process p runs seed p, as the stacked processes' first lanes do
        command += [f"seed={process}", f"run_dir={run_dir}/seed{process}"]
    else:
        command += [f"seeds=[{','.join(map(str, seeds))}]", f"run_dir={run_dir}/seed${{seed}}"]
    return command + extra


def window_of(run_dirs: list[Path], start: int, end: int) -> dict[str, float]:
    """Seed-env-steps/s of one process' lanes over env steps (start, end], and its phase split."""
    rows = {}
    for run_dir in run_dirs:
        with open(run_dir / "metrics.csv") as f:
            rows[run_dir] = {int(float(r["env_steps"])): r for r in csv.DictReader(f)}
        if start not in rows[run_dir] or end not in rows[run_dir]:
            raise RuntimeError(f"{run_dir}/metrics.csv has no row at env steps {start} and {end}")
    t0 = min(float(r[start]["wall_time"]) for r in rows.values())
    t1 = max(float(r[end]["wall_time"]) for r in rows.values())
    phases: dict[str, float] = {}
    for by_step in rows.values():
        for step, row in by_step.items():
            if start < step <= end:
                for key, value in row.items():
                    if key.startswith("time/") and value:
                        phases[key[5:]] = phases.get(key[5:], 0.0) + float(value)
    seed_steps = len(run_dirs) * (end - start)
    updates = sum(
        float(r[end]["policy/updates"]) - float(r[start]["policy/updates"]) for r in rows.values()
    )
    return {
        "seed_env_steps_per_s": seed_steps / (t1 - t0),
        "policy_ms_per_update": 1000 * phases.get("policy", 0.0) / updates if updates else None,
        "window_s": t1 - t0,
        "eval_s": phases.get("eval", 0.0),
        "phase_share": {k: v / sum(phases.values()) for k, v in phases.items()},
    }


def _mean(values: list[float | None]) -> float | None:
    kept = [v for v in values if v is not None]
    return sum(kept) / len(kept) if kept else None


def run_cell(
    name: str, task: str, algorithm: str, precision: str, s: int | None, window: tuple[int, int],
    processes: int, extra: list[str], root: Path,
) -> dict:
    """``processes`` processes of one cell side by side; their windows and the mean rate."""
    start, end = window
    procs, dirs = [], []
    for p in range(processes):
        run_dir = root / name.replace("/", "_") / f"process{p}"
        seeds = None if s is None else list(range(p * s, (p + 1) * s))
        command = run_command(task, algorithm, precision, seeds, p, end, run_dir, extra)
        run_dir.mkdir(parents=True)
        log = open(run_dir / "run.log", "w")
        procs.append((subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT), log))
        lanes = [p] if seeds is None else seeds
        dirs.append([run_dir / f"seed{seed}" for seed in lanes])
    for proc, log in procs:
        proc.wait()
        log.close()
        if proc.returncode:
            tail = (Path(log.name).read_text().splitlines() or [""])[-20:]
            raise RuntimeError(f"{name}: process failed ({proc.returncode}):\n" + "\n".join(tail))
    per_process = [window_of(lanes, start, end) for lanes in dirs]
    rate = sum(w["seed_env_steps_per_s"] for w in per_process) / processes
    without_eval = sum(
        len(lanes) * (end - start) / (w["window_s"] - w["eval_s"])  # lanes evaluate in turn
        for w, lanes in zip(per_process, dirs)
    ) / processes
    cell = {
        "task": task, "algorithm": algorithm, "precision": precision, "seeds": s,
        "window": [start, end], "extra_overrides": extra,
        "seed_env_steps_per_s_per_core": rate,
        "ms_per_env_step_and_seed": 1000.0 / rate,
        "ms_per_env_step_and_seed_without_eval": 1000.0 / without_eval,
        "policy_ms_per_update": _mean([w["policy_ms_per_update"] for w in per_process]),
        "processes": per_process,
    }
    print(f"{name:<48} {rate:8.2f} seed-env-steps/s per core  ({1000 / rate:7.1f} ms per "
          f"env step and seed; policy {per_process[0]['phase_share'].get('policy', 0):.0%})",
          flush=True)
    return cell


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", nargs="+", default=CELLS, help="task/algorithm pairs")
    parser.add_argument("--seeds", type=int, nargs="*", default=[1, 2, 5, 10], help="fp32 S")
    parser.add_argument("--bf16-seeds", type=int, nargs="*", default=[1, 2, 5, 10])
    parser.add_argument(
        "--bf16-cells", nargs="*", help="the cells with bf16, mbrl_window among them (default: all)"
    )
    parser.add_argument("--window", type=int, nargs=2, default=[750, 1000])
    parser.add_argument("--random-frames", type=int, default=500)
    parser.add_argument("--processes", type=int, default=2, help="side by side, 1 core each")
    parser.add_argument("--mbrl-window", action="store_true")
    parser.add_argument("--mbrl-seeds", type=int, nargs="*", default=[5])
    parser.add_argument("--out", default="benchmarks/results/whole_run_throughput.json")
    args = parser.parse_args()
    if not args.random_frames < args.window[0] < args.window[1]:
        parser.error("--window must start after --random-frames and end after it starts")

    plan = []  # (name, task, algorithm, precision, S or None, window, extra overrides)
    random = [f"task.init_random_frames={args.random_frames}"]
    for cell in args.cells:
        task, algorithm = cell.split("/")
        plan.append((f"{cell}/today", task, algorithm, "fp32", None, args.window, random))
        bf16 = args.bf16_seeds if args.bf16_cells is None or cell in args.bf16_cells else []
        for precision, counts in (("fp32", args.seeds), ("bf16", bf16)):
            for s in counts:
                name = f"{cell}/{precision}/S{s}"
                plan.append((name, task, algorithm, precision, s, args.window, random))
    if args.mbrl_window:
        standard = ["preset=standard", "task.init_random_frames=500"]
        for algorithm in ("cvae_mbpo", "mbpo"):
            cell = f"mbrl_window/inverted_pendulum/{algorithm}"
            plan.append((f"{cell}/today", "inverted_pendulum", algorithm, "fp32", None,
                         (500, 2000), standard))
            for precision, counts in (("fp32", args.mbrl_seeds), ("bf16", args.mbrl_seeds)):
                if precision == "bf16" and args.bf16_cells is not None and (
                    "mbrl_window" not in args.bf16_cells
                ):
                    continue
                for s in counts:
                    plan.append((f"{cell}/{precision}/S{s}", "inverted_pendulum", algorithm,
                                 precision, s, (500, 2000), standard))

    results = {}
    with tempfile.TemporaryDirectory(prefix="whole_run_") as root:
        for name, *spec in plan:
            results[name] = run_cell(name, *spec[:5], args.processes, spec[5], Path(root))
    for name, cell in results.items():  # ratios to today's process of the same cells
        today = results[name.rsplit("/", 2)[0] + "/today"] if not name.endswith("today") else cell
        cell["ratio_to_today"] = (
            cell["seed_env_steps_per_s_per_core"] / today["seed_env_steps_per_s_per_core"]
        )
    write_json(
        {
            "benchmark": "whole_run_throughput",
            "config": vars(args),
            "machine": machine_info(),
            "command": command_line(),
            "results": results,
        },
        args.out,
    )


if __name__ == "__main__":
    main()
