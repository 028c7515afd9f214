"""Stacked-seed SAC updates: seed-updates per second of StackedSACUpdater against SACUpdater. Not a test.

Issue 21's table: SAC of 2x256 ReLU (actor and twin critics), observation 11, action 3, batch 256
of random transitions, 1 torch thread. For each precision (fp32, bf16 autocast) the variants are

    updater          today's SACUpdater(compile=False), one seed per call
    updater_compile  SACUpdater(compile=True) (with --compile; inductor)
    stacked_S        StackedSACUpdater over S seeds, one batched call updates all S
    stacked_compile_S  the same with compile=True (with --compile)

Each variant is timed over ``--steps`` calls per repeat, interleaved over ``--repeats`` (every
variant sees the same machine load), after ``--warmup`` calls; the rate is seed-updates/s
(calls/s x S), the median over repeats, by wall clock and by this process' CPU time (with one
thread, far less sensitive to other processes on a shared machine). Ratios are to the eager
``updater`` of the same precision and to fp32's eager ``updater`` (today's default), taken in
this one process. The JSON file holds the settings, the command and the machine.

    python benchmarks/stacked_sac_throughput.py [--seeds 1 2 5 10] [--precisions fp32 bf16]
        [--steps 20] [--repeats 3] [--warmup 2] [--threads 1] [--compile]
        [--out benchmarks/results/stacked_sac_throughput.json]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import torch
from _update_bench import random_batches
from sac_update_throughput import ACT, OBS, make_updater  # the same SAC and sizes

from torchrl_cvae.analysis.report import command_line, machine_info, write_json
from torchrl_cvae.trainers import StackedSACUpdater
from torchrl_cvae.utils import autocast


def variants_for(args: argparse.Namespace, precision: str) -> dict[str, tuple[Callable, int]]:
    """name -> (one call, seed-updates per call), each call under ``precision``."""
    cells = tuple(args.cells)
    batches = random_batches(4 * max(args.seeds), args.batch_size, OBS, ACT)
    calls = {"n": 0}

    def under_precision(fn: Callable) -> Callable:
        def call() -> None:
            calls["n"] += 1
            with autocast(precision, "cpu"):
                fn(calls["n"])

        return call

    single = make_updater(0, False, cells)
    out = {"updater": (under_precision(lambda k: single.update(batches[k % 4])), 1)}
    if args.compile:
        compiled = make_updater(0, True, cells)
        out["updater_compile"] = (under_precision(lambda k: compiled.update(batches[k % 4])), 1)
    for s in args.seeds:
        seed_batches = [batches[4 * i: 4 * i + 4] for i in range(s)]
        for name, compile in (("stacked", False), ("stacked_compile", True)):
            if compile and not args.compile:
                continue
            stacked = StackedSACUpdater([make_updater(i, False, cells) for i in range(s)],
                                        compile=compile)

            def update(k: int, stacked=stacked, seed_batches=seed_batches) -> None:
                stacked.update([b[k % 4] for b in seed_batches])

            out[f"{name}_{s}"] = (under_precision(update), s)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 5, 10])
    parser.add_argument("--precisions", nargs="+", default=["fp32", "bf16"])
    parser.add_argument("--steps", type=int, default=20, help="calls per timed repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--cells", type=int, nargs="+", default=[256, 256])
    parser.add_argument("--compile", action="store_true", help="add SACUpdater(compile=True)")
    parser.add_argument("--out", default="benchmarks/results/stacked_sac_throughput.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    variants = {}
    for precision in args.precisions:
        for name, item in variants_for(args, precision).items():
            variants[f"{precision}/{name}"] = item
    compile_s = {}
    for name, (fn, _) in variants.items():  # warm-up (compiles the compiled variants)
        start = time.perf_counter()
        for _ in range(args.warmup):
            fn()
        compile_s[name] = round(time.perf_counter() - start, 1)
    wall: dict[str, list[float]] = {name: [] for name in variants}
    cpu: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(args.repeats):  # interleaved
        for name, (fn, seeds) in variants.items():
            start_wall, start_cpu = time.perf_counter(), time.process_time()
            for _ in range(args.steps):
                fn()
            wall[name].append(args.steps * seeds / (time.perf_counter() - start_wall))
            cpu[name].append(args.steps * seeds / (time.process_time() - start_cpu))

    results = {}
    for name in variants:
        precision = name.split("/")[0]
        row = {}
        for clock, rates in (("wall", wall), ("cpu", cpu)):
            median = statistics.median(rates[name])
            row[f"seed_updates_per_s_{clock}"] = round(median, 2)
            row[f"ratio_to_same_precision_updater_{clock}"] = round(
                median / statistics.median(rates[f"{precision}/updater"]), 3)
            if "fp32/updater" in rates:
                row[f"ratio_to_fp32_updater_{clock}"] = round(
                    median / statistics.median(rates["fp32/updater"]), 3)
            row[f"all_repeats_{clock}"] = [round(x, 2) for x in rates[name]]
        results[name] = row

    print(f"threads={torch.get_num_threads()} batch={args.batch_size} cells={args.cells} "
          f"{args.repeats} repeats x {args.steps} calls; median seed-updates/s (CPU-time clock)")
    print(f"{'variant':<24} {'wall/s':>9} {'cpu/s':>9} {'/same prec.':>12} {'/fp32 updater':>14}")
    for name, row in results.items():
        print(f"{name:<24} {row['seed_updates_per_s_wall']:>9.2f} "
              f"{row['seed_updates_per_s_cpu']:>9.2f} "
              f"{row['ratio_to_same_precision_updater_cpu']:>12.3f} "
              f"{row.get('ratio_to_fp32_updater_cpu', float('nan')):>14.3f}")
    write_json(
        {
            "benchmark": "stacked_sac_throughput",
            "config": {"observation_dim": OBS, "action_dim": ACT, **vars(args)},
            "machine": machine_info(),
            "command": command_line(),
            "results": results,
            "warmup_s": compile_s,  # the compiled variants' compilation is in their warm-up
        },
        args.out,
    )


if __name__ == "__main__":
    main()
