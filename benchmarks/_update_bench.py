"""What the update-throughput benchmarks share: batches, timing, compiling variants, the report."""

from __future__ import annotations

import argparse
import copy
import statistics
import time
import traceback
from collections.abc import Callable

import torch
from torchrl_cvae.analysis.report import command_line, machine_info, write_json
from tensordict import TensorDict
from torch import nn

Update = Callable[[TensorDict], object]


def common_args(description: str, default_out: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--out", default=default_out)
    parser.add_argument(
        "--threads", type=int, default=None, help="torch threads (default: torch's)"
    )
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=50, help="updates per timed repeat")
    parser.add_argument("--warmup", type=int, default=10)
    parser.add_argument(
        "--cells", type=int, nargs="+", default=[256, 256], help="hidden widths of every net"
    )
    parser.add_argument(
        "--clock",
        choices=("wall", "cpu"),
        default="wall",
        help="wall: perf_counter; cpu: this process' CPU time (with --threads 1, far less "
        "sensitive to other processes on a shared machine, but blind to idle waits)",
    )
    args = parser.parse_args()
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    return args


def random_batches(n: int, batch_size: int, obs_dim: int, act_dim: int) -> list[TensorDict]:
    """``n`` batches of random transitions, actions in ``[-1, 1]``, 5 % terminal."""

    def one() -> TensorDict:
        flags = torch.rand(batch_size, 1) < 0.05
        return TensorDict(
            observation=torch.randn(batch_size, obs_dim),
            action=torch.rand(batch_size, act_dim) * 2 - 1,
            next=TensorDict(
                observation=torch.randn(batch_size, obs_dim),
                reward=torch.randn(batch_size, 1),
                done=flags,
                terminated=flags.clone(),
                batch_size=[batch_size],
            ),
            batch_size=[batch_size],
        )

    return [one() for _ in range(n)]


def with_params(module: nn.Module, params: TensorDict) -> nn.Module:
    """A copy of ``module`` whose parameters are fresh clones of ``params`` (keys: module paths)."""
    module = copy.deepcopy(module)
    for key, value in params.items(True, True):
        owner = module.get_submodule(".".join(key[:-1]))
        if key[-1] in owner._buffers:  # e.g. TanhModule's bounds: stay buffers
            owner.register_buffer(key[-1], value.detach().clone())
        else:
            setattr(owner, key[-1], nn.Parameter(value.detach().clone()))
    return module


def add_compiled(
    variants: dict[str, Update],
    compile_info: dict[str, dict],
    name: str,
    build: Callable[[], Update],
    batches: list[TensorDict],
) -> None:
    """Build ``name``, run it 3 times (the first calls compile) and record how long it took."""
    start = time.perf_counter()
    try:
        fn = build()
        for i in range(3):  # first calls compile (and may recompile once)
            fn(batches[i])
        variants[name] = fn
        compile_info[name] = {"ok": True, "compile_s": round(time.perf_counter() - start, 2)}
    except Exception as err:  # noqa: BLE001 - report, don't hide: compile may fail on a CPU
        compile_info[name] = {
            "ok": False,
            "error": f"{type(err).__name__}: {err}",
            "traceback": traceback.format_exc(limit=3),
        }


def measure_and_report(
    name: str,
    args: argparse.Namespace,
    config: dict,
    variants: dict[str, Update],
    compile_info: dict[str, dict],
    batches: list[TensorDict],
    references: tuple[str, ...] = ("hand_written", "hand_written_compile"),
) -> dict:
    """Time the variants interleaved over repeats, print a table, write the JSON; return results.

    Each variant's ``ratio_to_<reference>`` is its median updates/s over the reference's.
    """
    for fn in variants.values():
        for i in range(args.warmup):
            fn(batches[i % len(batches)])
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    rates: dict[str, list[float]] = {key: [] for key in variants}
    for _ in range(args.repeats):  # interleaved: every variant sees the same machine load
        for key, fn in variants.items():
            start = clock()
            for i in range(args.steps):
                fn(batches[i % len(batches)])
            rates[key].append(args.steps / (clock() - start))

    refs = [ref for ref in references if ref in rates]
    medians = {key: statistics.median(r) for key, r in rates.items()}
    # the best repeat is the least disturbed by other processes: on a shared machine compare those
    bests = {key: max(r) for key, r in rates.items()}
    results = {
        key: {
            "updates_per_s": round(medians[key], 1),
            **{f"ratio_to_{ref}": round(medians[key] / medians[ref], 3) for ref in refs},
            "best_updates_per_s": round(bests[key], 1),
            **{f"best_ratio_to_{ref}": round(bests[key] / bests[ref], 3) for ref in refs},
            "all_repeats": [round(x, 1) for x in r],
        }
        for key, r in rates.items()
    }
    print(
        f"threads={torch.get_num_threads()} batch={args.batch_size} "
        f"repeats={args.repeats}x{args.steps} updates, {args.clock} clock; "
        "median (best) of the repeats"
    )
    print(f"{'variant':<22} {'updates/s':>16}" + "".join(f" {'/' + ref:>24}" for ref in refs))
    for key, row in results.items():
        ratios = "".join(
            f" {row[f'ratio_to_{ref}']:>15.3f} ({row[f'best_ratio_to_{ref}']:.3f})" for ref in refs
        )
        print(f"{key:<22} {row['updates_per_s']:>8.1f} ({row['best_updates_per_s']:>5.1f}){ratios}")
    for key, info in compile_info.items():
        print(f"{key}: " + (f"compiled in {info['compile_s']} s" if info["ok"] else info["error"]))
    payload = {
        "benchmark": name,
        "config": {**config, **vars(args)},
        "machine": machine_info(),
        "command": command_line(),
        "results": results,
        "compile": compile_info,
    }
    write_json(payload, args.out)
    return results
