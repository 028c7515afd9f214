"""A rollout gate's uncertainty signal over a whole rollout batch, in one piece and in chunks.

Not a test. A gate (``gate=macura|m2ac``) scores every branch at every rollout step, 100,000 of
them in MBPO's batch, and the CVAE's signals take K = 8 latent draws each. In one piece the
activations are K x 100,000 x 200 floats (640 MB) and the element-wise work waits on memory;
``uncertainty_signal(chunk_size=...)`` computes a few thousand transitions at a time. Both world
models at their paper sizes, untrained (the cost does not depend on the weights), Hopper-v5 sizes
(obs 11, act 3), interleaved repeats, median seconds. A gate computes only its own signal: the
second table sets each CVAE signal alone against all five at once, in chunks of 4,096:

    python benchmarks/gate_signal_throughput.py [--out benchmarks/results/gate_signal.json]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from torchrl_cvae.analysis.report import command_line, machine_info, write_json

from torchrl_cvae import CVAE, GaussianEnsemble
from torchrl_cvae.evaluation import CVAE_SIGNALS, cvae_uncertainty, uncertainty_signal

OBS, ACT = 11, 3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benchmarks/results/gate_signal_throughput.json")
    parser.add_argument("--states", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--chunks", type=int, nargs="+", default=[1024, 4096, 16384])
    args = parser.parse_args()
    torch.manual_seed(0)
    obs, act = torch.randn(args.states, OBS), torch.rand(args.states, ACT) * 2 - 1
    models = {
        "cvae latent_gjs": (CVAE(OBS, ACT), "latent_gjs"),
        "ensemble gjs": (GaussianEnsemble(OBS, ACT), "gjs"),
    }
    sizes = [args.states, *args.chunks]  # the first: the whole batch in one piece
    seconds = {(name, size): [] for name in models for size in sizes}
    for _ in range(args.repeats):
        for name, (model, signal) in models.items():
            for size in sizes:
                score = uncertainty_signal(model, signal, chunk_size=size)
                start = time.perf_counter()
                score(obs, act)
                seconds[name, size].append(time.perf_counter() - start)
    results = {}
    for name in models:
        whole = statistics.median(seconds[name, args.states])
        results[name] = {
            "whole_batch_seconds": whole,
            **{
                f"chunk_{size}": dict(
                    seconds_median=statistics.median(seconds[name, size]),
                    speedup=whole / statistics.median(seconds[name, size]),
                )
                for size in args.chunks
            },
        }
        print(
            name,
            {
                k: (round(v["speedup"], 2) if isinstance(v, dict) else round(v, 2))
                for k, v in results[name].items()
            },
        )
    alone = signal_alone(obs, act, args.repeats)
    print(
        "cvae, one signal against all at once:",
        {k: round(v["speedup"], 2) for k, v in alone.items()},
    )
    write_json(
        dict(
            benchmark="gate_signal_throughput",
            states=args.states,
            draws=8,
            results=results,
            cvae_signal_alone_chunk_4096=alone,
            machine=machine_info(),
            command=command_line(),
        ),
        args.out,
    )


def signal_alone(obs: torch.Tensor, act: torch.Tensor, repeats: int, chunk: int = 4096) -> dict:
    """Seconds of each CVAE signal computed alone (as a gate does) and of all of them at once."""
    cvae = CVAE(OBS, ACT)

    def every_signal(o, a):
        return [cvae_uncertainty(cvae, o_, a_) for o_, a_ in zip(o.split(chunk), a.split(chunk))]

    jobs = {"all": every_signal}
    jobs.update({name: uncertainty_signal(cvae, name, chunk_size=chunk) for name in CVAE_SIGNALS})
    seconds = {name: [] for name in jobs}
    for _ in range(repeats):
        for name, job in jobs.items():
            start = time.perf_counter()
            job(obs, act)
            seconds[name].append(time.perf_counter() - start)
    every = statistics.median(seconds["all"])
    return {
        name: dict(
            seconds_median=statistics.median(seconds[name]),
            speedup=every / statistics.median(seconds[name]),
        )
        for name in jobs
    }


if __name__ == "__main__":
    main()
