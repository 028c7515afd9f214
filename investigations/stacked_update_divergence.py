"""How far stacked SAC updates drift from a seed's own updater at the pipeline's sizes. Not a test.

    python investigations/stacked_update_divergence.py [--updates 1 5 20 200] \
        [--out investigations/results/stacked_update_divergence.json]

The question: on InvertedPendulum, five ``cvae_mbpo`` seeds stacked in one process reached the
return threshold sooner than the same seeds one per process
(``results/paper150_inverted_pendulum_10seeds/README.md``, "Learning unchanged?"), while the tests
find the two equal to a relative 1e-4 on the smoke preset (16-unit networks, eager updates). Is
the stacked updater's arithmetic another algorithm at the pipeline's sizes, or the same one with
rounding that grows?

Five updaters of one seed (InvertedPendulum's sizes: observation 4, action 1 in [-3, 3]; actor and
twin critics 256 x 256, batch 256) take the same batches, with the same noise drawn before each
update: ``SACUpdater`` eager (the reference), ``SACUpdater`` compiled, ``SACUpdater`` eager with
every initial weight changed by a relative ``--perturb`` (how a change of rounding size grows), and
seed 0 of a two-seed ``StackedSACUpdater`` eager and compiled. After each count of updates the
script records, per updater, the largest relative distance over the loss module's tensors to the
reference's (the norm of the difference over the norm of the reference's tensor), and how far the
target critics moved from their start (a check that the Polyak updates run).
"""

from __future__ import annotations

import argparse
import json

import torch
from tensordict import TensorDict
from torchrl.data import Bounded

from torchrl_cvae.analysis.report import machine_info, write_json
from torchrl_cvae.modules import make_sac_actor, make_sac_qvalue
from torchrl_cvae.trainers import SACUpdater, StackedSACUpdater

OBS, ACT, BATCH, CELLS = 4, 1, 256, (256, 256)
SPEC = Bounded(-3 * torch.ones(ACT), 3 * torch.ones(ACT), shape=(ACT,))


def make_updater(compile: bool) -> SACUpdater:
    torch.manual_seed(0)
    actor = make_sac_actor(OBS, SPEC, num_cells=CELLS)
    qvalue = make_sac_qvalue(OBS, ACT, num_cells=CELLS)
    return SACUpdater(actor, qvalue, action_spec=SPEC, compile=compile)


def make_batches(n: int) -> list[TensorDict]:
    gen = torch.Generator().manual_seed(1)
    batches = []
    for _ in range(n):
        done = torch.rand(BATCH, 1, generator=gen) < 0.05
        batches.append(
            TensorDict(
                observation=torch.randn(BATCH, OBS, generator=gen),
                action=torch.rand(BATCH, ACT, generator=gen) * 6 - 3,
                next=TensorDict(
                    observation=torch.randn(BATCH, OBS, generator=gen),
                    reward=torch.randn(BATCH, 1, generator=gen),
                    done=done,
                    terminated=done.clone(),
                    batch_size=[BATCH],
                ),
                batch_size=[BATCH],
            )
        )
    return batches


def tensors(updater: SACUpdater) -> dict[str, torch.Tensor]:
    state = updater.loss_module.state_dict()
    return {k: v.detach().clone().float() for k, v in state.items() if torch.is_tensor(v)}


def single(batches: list[TensorDict], compile: bool, perturb: float = 0.0) -> SACUpdater:
    updater = make_updater(compile)
    if perturb:  # every weight times (1 + perturb * N(0, 1)): how rounding-sized changes grow
        gen = torch.Generator().manual_seed(2)
        with torch.no_grad():
            for p in updater.loss_module.parameters():
                p.mul_(1 + perturb * torch.randn(p.shape, generator=gen))
    for i, batch in enumerate(batches):
        torch.manual_seed(1000 + i)  # the noise SACLoss draws
        updater.update(batch.clone())
    return updater


def stacked(batches: list[TensorDict], compile: bool) -> SACUpdater:
    updaters = [make_updater(False), make_updater(False)]
    batched = StackedSACUpdater(updaters, compile=compile)
    for i, batch in enumerate(batches):
        noise = []
        for _ in updaters:  # each seed the draws its own updater would make
            torch.manual_seed(1000 + i)
            noise.append(batched.draw_noise(BATCH))
        batched.update([batch.clone(), batch.clone()], noise=torch.stack(noise))
    return updaters[0]  # its tensors are views of seed 0's rows


def relative(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor], keys) -> float:
    return max(((a[k] - b[k]).norm() / (b[k].norm() + 1e-12)).item() for k in keys)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, nargs="+", default=[1, 5, 20, 200])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument(
        "--perturb",
        type=float,
        default=1e-8,
        help="relative size of the perturbation of the single_perturbed run",
    )
    parser.add_argument("--out", default="investigations/results/stacked_update_divergence.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    start = tensors(make_updater(False))
    targets = [k for k in start if "target" in k]
    results = []
    for n in args.updates:
        batches = make_batches(n)
        reference = tensors(single(batches, compile=False))
        row = {"updates": n, "reference_targets_moved": relative(reference, start, targets)}
        for name, run in (
            ("single_compiled", lambda: single(batches, True)),
            ("single_perturbed", lambda: single(batches, False, args.perturb)),
            ("stacked_eager", lambda: stacked(batches, False)),
            ("stacked_compiled", lambda: stacked(batches, True)),
        ):
            got = tensors(run())
            row[name] = relative(got, reference, reference)
            row[f"{name}_targets_moved"] = relative(got, start, targets)
        results.append(row)
        print(json.dumps({k: (f"{v:.2e}" if isinstance(v, float) else v) for k, v in row.items()}))
    payload = {
        "benchmark": "stacked_update_divergence",
        "config": {"obs": OBS, "act": ACT, "batch": BATCH, "cells": list(CELLS), **vars(args)},
        "machine": machine_info(),
        "results": results,
    }
    write_json(payload, args.out)


if __name__ == "__main__":
    main()
