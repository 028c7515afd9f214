"""Why ``SACUpdater(compile=True)`` changes inductor's partitioner: the bool-mask store. Not a test.

Times, eager and compiled with inductor, a few elementwise ops on a ``2 x 256 x 256`` float tensor
(the size of a twin-critic hidden layer at batch 256). On this 2-core AVX-512 CPU with torch
2.13, any compiled kernel that writes a ``bool`` tensor (``x <= 0``, the ReLU mask that
AOTAutograd's default min-cut partitioner saves for the backward) is about 25x slower than
eager, while float outputs are as fast as eager. Results go to a JSON file.

    python investigations/inductor_mask_store.py [--threads N] [--out investigations/results/inductor_mask_store.json]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import torch
from torchrl_cvae.analysis.report import machine_info, write_json

CASES: dict[str, Callable[[torch.Tensor], object]] = {
    "relu (float out)": lambda x: torch.relu(x),
    "relu * 2 (float out)": lambda x: torch.relu(x) * 2,
    "x <= 0 (bool out)": lambda x: x <= 0,
    "relu and x <= 0 (float + bool out)": lambda x: (torch.relu(x), x <= 0),
    "(x <= 0).float() (float out)": lambda x: (x <= 0).float(),
}


def microseconds(fn: Callable[[], object], calls: int, repeats: int) -> float:
    for _ in range(20):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        times.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="investigations/results/inductor_mask_store.json")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--calls", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    x = torch.randn(2, 256, 256)
    results = {}
    print(f"threads={torch.get_num_threads()}  median microseconds per call")
    print(f"{'case':<36} {'eager':>8} {'inductor':>9}")
    for name, fn in CASES.items():
        compiled = torch.compile(fn)
        eager_us = microseconds(lambda fn=fn: fn(x), args.calls, args.repeats)
        compiled_us = microseconds(lambda c=compiled: c(x), args.calls, args.repeats)
        results[name] = {"eager_us": round(eager_us, 1), "inductor_us": round(compiled_us, 1)}
        print(f"{name:<36} {eager_us:>8.1f} {compiled_us:>9.1f}")
    payload = {
        "benchmark": "inductor_mask_store",
        "config": {"shape": list(x.shape), **vars(args)},
        "machine": machine_info(),
        "results": results,
    }
    write_json(payload, args.out)

if __name__ == "__main__":
    main()
