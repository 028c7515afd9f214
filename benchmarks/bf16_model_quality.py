"""World models trained in bf16 against fp32: one-step test errors on Hopper-v5. Not a test.

Issue 21's check that ``precision=bf16`` does not spoil the world models: the CVAE and MBPO's
ensemble at their paper sizes, each trained one round to early stopping by this project's trainers
on the random-policy Hopper-v5 transitions of :mod:`world_model_efficiency` (the same data for
every run), with the round inside :func:`torchrl_cvae.utils.autocast` as the pipeline runs it,
for each ``--seeds`` (the models' initialisation, split and batch order) in fp32 and in bf16. Each
trained model's errors on the test transitions (which neither trainer saw) are scored twice: in
float32, and under bf16 autocast as a bf16 run's rollouts see it. Reported per seed and as the
ratio of bf16's mean over seeds to fp32's, beside fp32's own spread over seeds (a ratio within
that spread is no difference this check can see). The aim is a bf16 one-step MSE within 5 % of
fp32's.

    python benchmarks/bf16_model_quality.py [--seeds 0 1 2] [--transitions 10000]
        [--max-epochs 200] [--out benchmarks/results/bf16_model_quality.json]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from world_model_efficiency import ACT, OBS, collect, model_quality  # the same data and scores

from torchrl_cvae import CVAE, GaussianEnsemble
from torchrl_cvae.analysis.report import command_line, machine_info, write_json
from torchrl_cvae.trainers import CVAEModelTrainer, EnsembleModelTrainer
from torchrl_cvae.utils import PRECISIONS, autocast

MODELS = {
    "cvae": lambda max_epochs: CVAEModelTrainer(CVAE(OBS, ACT), max_epochs=max_epochs),
    "ensemble": lambda max_epochs: EnsembleModelTrainer(
        GaussianEnsemble(OBS, ACT), max_epochs=max_epochs
    ),
}


def trained(name: str, precision: str, seed: int, data, test, max_epochs: int) -> dict:
    """One model trained one round at ``precision``; its round and its test scores."""
    torch.manual_seed(seed)
    trainer = MODELS[name](max_epochs)
    model = trainer.cvae if name == "cvae" else trainer.ensemble
    start = time.perf_counter()
    with autocast(precision, "cpu"):
        metrics = trainer.train(data)
    seconds = time.perf_counter() - start
    scores = {}
    for scored_in in PRECISIONS:
        with autocast(scored_in, "cpu"):
            scores[scored_in] = model_quality(trainer, test, model.target_normalizer)
    weights = {p.dtype for p in model.parameters()}
    return dict(
        seconds=seconds,
        epochs={k: v for k, v in metrics.items() if k.endswith("_epochs")},
        weights_dtype=sorted(str(d) for d in weights),
        test=scores,
    )


def summary(runs: dict, name: str, seeds: list[int]) -> dict:
    """bf16 over fp32 of the mean one-step MSE (scored in each run's own precision), and fp32's
    spread: its seeds' min and max over their mean."""
    out = {}
    for key in ("one_step_mse", "reward_mse"):
        own = {p: [runs[name][p][s]["test"][p][key] for s in seeds] for p in PRECISIONS}
        fp32_mean = statistics.mean(own["fp32"])
        out[key] = dict(
            fp32_mean=fp32_mean,
            bf16_mean=statistics.mean(own["bf16"]),
            bf16_over_fp32=statistics.mean(own["bf16"]) / fp32_mean,
            fp32_spread=[min(own["fp32"]) / fp32_mean, max(own["fp32"]) / fp32_mean],
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--models", nargs="+", choices=sorted(MODELS), default=sorted(MODELS))
    parser.add_argument("--transitions", type=int, default=10_000)
    parser.add_argument("--test-transitions", type=int, default=2_000)
    parser.add_argument("--max-epochs", type=int, default=200, help="cap of each training phase")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", default="benchmarks/results/bf16_model_quality.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    data = collect(args.transitions, seed=0)
    test = collect(args.test_transitions, seed=1)

    runs: dict = {name: {p: {} for p in PRECISIONS} for name in args.models}
    for seed in args.seeds:
        for name in args.models:
            for precision in PRECISIONS:
                run = trained(name, precision, seed, data, test, args.max_epochs)
                runs[name][precision][seed] = run
                print(f"{name:9s} {precision} seed {seed}: {run['seconds']:7.1f} s "
                      f"{run['epochs']} one-step MSE {run['test'][precision]['one_step_mse']:.6f}",
                      flush=True)
    results = {name: summary(runs, name, args.seeds) for name in args.models}
    for name, row in results.items():
        mse = row["one_step_mse"]
        print(f"{name:9s} one-step MSE bf16/fp32 {mse['bf16_over_fp32']:.3f} "
              f"(fp32 seeds {mse['fp32_spread'][0]:.3f}-{mse['fp32_spread'][1]:.3f} of their mean)")
    write_json(
        {
            "benchmark": "bf16_model_quality",
            "config": vars(args),
            "machine": machine_info(),
            "command": command_line(),
            "results": results,
            "runs": runs,
        },
        args.out,
    )


if __name__ == "__main__":
    main()
