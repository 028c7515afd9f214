"""Why MBPO's ensemble on Reacher seed 4 stopped after 27, 6, 5, 5, 9, 5, 5 epochs. Not a test.

``results/paper150_reacher/runs/mbpo/seed4`` ended every model-training round after 5-9 epochs
(27 in the first) with a hold-out score of 0.53-0.61, where every other Reacher MBPO and AMPO
seed trained about 100 epochs a round and reached 0.03-0.07. This script replays the first round
from the exact state of a run and asks two questions.

Input: pipeline runs of the random phase and the first model round (5,000 env steps), one per
seed, made (when missing) with the run's own command::

    python sota_scripts/cvae_mbpo.py task=reacher algorithm=mbpo seed=<s> total_frames=5000 \\
        'keep_checkpoints_at=[5000]' threads=1 progress=false run_dir=<runs-root>/mbpo_seed<s>_5000

Their ``checkpoint_5000.pt`` holds the 5,000 real transitions and the model after round 1; their
round 1 reproduces the committed CSVs (the round sees only random-policy data, which the code
changes since have not touched): seed 4 27 epochs, hold-out 0.6015; seed 0 100 epochs, 0.4500.

* ``curves``: the run's initial ensemble and trainer (the recipe built as the run builds it: the
  same seed, the same weights) train round 1 on the checkpoint's transitions for ``--epochs``
  epochs without stopping (hold-out split and bootstrap drawn after ``torch.manual_seed`` of each
  ``--split-seeds``). Every epoch records the trainer's score (per-member hold-out MSE of the
  ensemble's targets) and the MSE of each target dimension in standardised units (the train
  split's mean and std of (Δs, r), whatever the model's own target units), averaged over members.
  The stopping rule (``patience``, ``min_improvement``) is replayed on the scores with both
  baselines (``before_training``: the score before the first epoch; ``first_epoch``: MBPO's) to
  give the epoch each would have stopped at. Two settings: ``model.normalize_targets=true`` (the
  runs) and ``false`` (raw targets, as MBPO's ``bnn.py`` and mbrl-lib train them).
* ``rounds``: from the run's state after its round 1 (weights and Adam state of
  ``checkpoint_5000.pt``), ``--rounds`` further rounds on the same transitions, each as the
  trainer runs it (a new split, bootstrap and normaliser fit), once per baseline: epochs, best
  hold-out score, real-unit next-state MSE per round. (The real later rounds add 250 policy
  transitions each; the question here is only whether a round can move the model.)

    OMP_NUM_THREADS=1 python investigations/ensemble_early_stopping.py \\
        [--seeds 4 0] [--epochs 100] [--split-seeds 0] [--rounds 6] \\
        [--runs-root runs/ensemble_early_stopping] \\
        [--out investigations/results/ensemble_early_stopping.json]
    OMP_NUM_THREADS=1 python investigations/ensemble_early_stopping.py --quick  # smoke run
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time
from typing import Any

import torch
from omegaconf import OmegaConf

import torchrl_cvae.trainers.ensemble_model_trainer as ensemble_trainer_module
from torchrl_cvae.analysis.report import command_line, machine_info, write_json
from torchrl_cvae.pipeline.config import validate
from torchrl_cvae.pipeline.factories import make_env
from torchrl_cvae.pipeline.recipes import make_recipe
from torchrl_cvae.trainers.early_stopping import BASELINES, FitResult

#: Reacher-v5's observation (10 dims) and the reward: the ensemble's target is (Δs, r).
TARGET_NAMES = [
    *(
        f"d_{n}"
        for n in (
            "cos_q1",
            "cos_q2",
            "sin_q1",
            "sin_q2",
            "target_x",
            "target_y",
            "qvel1",
            "qvel2",
            "tip_minus_target_x",
            "tip_minus_target_y",
        )
    ),
    "reward",
]
CHECKPOINT_STEPS = 5000


# ------------------------------------------------------------------------------------ the runs
def ensure_run(root: str, seed: int) -> str:
    """The run folder of ``seed``'s first 5,000 env steps, made with the pipeline if missing."""
    run = os.path.join(root, f"mbpo_seed{seed}_{CHECKPOINT_STEPS}")
    if os.path.isfile(os.path.join(run, f"checkpoint_{CHECKPOINT_STEPS}.pt")):
        return run
    command = [
        sys.executable,
        "sota_scripts/cvae_mbpo.py",
        "task=reacher",
        "algorithm=mbpo",
        f"seed={seed}",
        f"total_frames={CHECKPOINT_STEPS}",
        f"keep_checkpoints_at=[{CHECKPOINT_STEPS}]",
        "threads=1",
        "progress=false",
        f"run_dir={run}",
    ]
    print("making", run, flush=True)
    subprocess.run(command, check=True)
    return run


def build(run: str, normalize_targets: bool | None = None, checkpoint: bool = True):
    """The run's recipe, built as the run builds it (so its ensemble has the run's initial
    weights), its config, and (``checkpoint``) the checkpoint of the first 5,000 env steps."""
    raw = OmegaConf.load(os.path.join(run, "config.yaml"))
    if normalize_targets is not None:
        raw.model.normalize_targets = normalize_targets
    cfg = validate(raw)
    device = torch.device("cpu")
    torch.manual_seed(cfg.seed)  # as run_loop: the train env, the eval env, then the recipe
    env = make_env(cfg, cfg.seed, device)
    eval_env = make_env(cfg, cfg.seed + 10_000, device)
    recipe = make_recipe(cfg, env, device)
    env.close()
    eval_env.close()
    if not checkpoint:
        return recipe, cfg, None
    state = torch.load(os.path.join(run, f"checkpoint_{CHECKPOINT_STEPS}.pt"), weights_only=False)
    return recipe, cfg, state


# ------------------------------------------------------------------------------ the stopping rule
def replay_stop(
    scores: list[list[float]], baseline: str, patience: int, min_improvement: float
) -> dict[str, Any]:
    """Where ``fit_with_early_stopping``'s rule stops on a recorded score curve.

    ``scores[0]`` is the score before training, ``scores[k]`` after epoch k. Returns the stop
    epoch, the epoch whose weights would be restored (0: the weights before training) and the
    mean of the best scores.
    """
    if baseline == "before_training":
        best = list(scores[0])
    else:
        best = [math.inf] * len(scores[0])
    stale = snapshot = 0
    for epoch in range(1, len(scores)):
        current = scores[epoch]
        improved = []
        for b, c in zip(best, current):
            if baseline == "first_epoch" and b == math.inf:
                improved.append(math.isfinite(c))
            else:
                improved.append((b - c) / max(abs(b), 1e-8) > min_improvement)
        if any(improved):
            best = [c if i else b for b, c, i in zip(best, current, improved)]
            stale, snapshot = 0, epoch
        else:
            stale += 1
            if stale >= patience:
                return dict(stop_epoch=epoch, restored_epoch=snapshot, best=_mean(best))
    return dict(stop_epoch=None, restored_epoch=snapshot, best=_mean(best))  # ran to the end


def _mean(values: list[float]) -> float:
    return sum(values) / len(values)


# ---------------------------------------------------------------------------------- part: curves
def _raw_target(td) -> torch.Tensor:
    return torch.cat([td["next", "observation"] - td["observation"], td["next", "reward"]], -1)


def curves(run: str, normalize_targets: bool, split_seed: int, epochs: int) -> dict[str, Any]:
    """Round 1 from the run's initial weights, ``epochs`` epochs without stopping."""
    recipe, cfg, checkpoint = build(run, normalize_targets)
    trainer, ens = recipe.model_trainer, recipe.model_trainer.ensemble
    data = checkpoint["real_rb"]["data"]
    record: dict[str, Any] = dict(scores=[], per_dim=[])
    split: dict[str, Any] = {}

    original_split = ensemble_trainer_module.holdout_split
    original_fit = ensemble_trainer_module.fit_with_early_stopping

    def capture_split(*args, **kwargs):
        train, holdout = original_split(*args, **kwargs)
        target = _raw_target(train)
        split.update(holdout=holdout, mean=target.mean(0), std=target.std(0).clamp_min(1e-6))
        return train, holdout

    @torch.no_grad()
    def per_dim() -> list[float]:
        holdout = split["holdout"]
        cond = ens.condition(holdout["observation"], holdout["action"])
        loc, _ = ens(cond.expand(ens.num_members, -1, -1))
        pred = ens.target_normalizer.denormalize(loc)
        err = (pred - _raw_target(holdout)) / split["std"]
        return err.pow(2).mean((0, 1)).tolist()

    def long_fit(module, optimizer, loss_fn, batches, score_fn, **kwargs) -> FitResult:
        def score():
            value = score_fn()
            record["scores"].append(value.tolist())
            record["per_dim"].append(per_dim())
            return value

        kwargs.update(max_epochs=epochs, patience=epochs + 1, baseline="before_training")
        return original_fit(module, optimizer, loss_fn, batches, score, **kwargs)

    ensemble_trainer_module.holdout_split = capture_split
    ensemble_trainer_module.fit_with_early_stopping = long_fit
    try:
        torch.manual_seed(split_seed)
        start = time.perf_counter()
        trainer.train(data)
        seconds = time.perf_counter() - start
    finally:
        ensemble_trainer_module.holdout_split = original_split
        ensemble_trainer_module.fit_with_early_stopping = original_fit
    m = cfg.model
    record["stopping"] = {
        baseline: replay_stop(record["scores"], baseline, m.patience, m.min_improvement)
        for baseline in BASELINES
    }
    informative = [i for i, s in enumerate(split["std"].tolist()) if s > 1e-5]
    record["per_dim_mean_informative"] = [
        sum(row[i] for i in informative) / len(informative) for row in record["per_dim"]
    ]
    record.update(
        normalize_targets=normalize_targets,
        split_seed=split_seed,
        informative_dims=[TARGET_NAMES[i] for i in informative],
        constant_dims=[n for i, n in enumerate(TARGET_NAMES) if i not in informative],
        seconds=seconds,
    )
    return record


# ---------------------------------------------------------------------------------- part: rounds
def rounds(run: str, baseline: str, split_seed: int, num_rounds: int) -> list[dict[str, float]]:
    """``num_rounds`` rounds from the run's state after its round 1, under ``baseline``."""
    recipe, _, checkpoint = build(run)
    parts = recipe.stateful_parts()
    for name in ("world_model", "model_trainer"):
        parts[name].load_state_dict(checkpoint["parts"][name])
    trainer = recipe.model_trainer
    trainer.early_stopping_baseline = baseline
    data = checkpoint["real_rb"]["data"]
    torch.manual_seed(split_seed)
    out = []
    for _ in range(num_rounds):
        metrics = trainer.train(data)
        out.append(
            {
                k: metrics[k]
                for k in ("nll_epochs", "nll_holdout_best", "holdout_one_step_mse", "seconds")
            }
        )
        print(baseline, out[-1], flush=True)
    return out


# --------------------------------------------------------------------------- part: kept models
@torch.no_grad()
def score_kept_models(run: str, steps: list[int], horizon: int) -> dict[str, Any]:
    """Each kept model of a full run (``checkpoint_<K>.pt``) on the real transitions it never saw.

    The model of env step K is scored on transitions K..K+horizon of the run's last checkpoint's
    buffer (collected after that model's last round): per target dimension, the elites' mean
    squared error in the units of the first K transitions' standardised (Δs, r).
    """
    recipe, _, _ = build(run, checkpoint=False)
    ens = recipe.model_env.world_model
    last = torch.load(os.path.join(run, "checkpoint.pt"), weights_only=False)
    data = last["real_rb"]["data"][: last["loop"]["env_steps"]]
    out: dict[str, Any] = {}
    for k in steps:
        path = os.path.join(run, f"checkpoint_{k}.pt")
        if not os.path.isfile(path) or k + horizon > data.shape[0]:
            continue
        ens.load_state_dict(torch.load(path, weights_only=False)["parts"]["world_model"])
        seen, new = data[:k], data[k : k + horizon]
        mean, std = _raw_target(seen).mean(0), _raw_target(seen).std(0).clamp_min(1e-6)
        cond = ens.condition(new["observation"], new["action"])
        loc, _ = ens(cond.expand(ens.num_members, -1, -1))
        pred = ens.target_normalizer.denormalize(loc)[ens.elites.cpu()]
        per_dim = ((pred - _raw_target(new)) / std).pow(2).mean((0, 1))
        constant = ((mean - _raw_target(new)) / std).pow(2).mean(0)  # the mean predictor
        informative = [i for i, v in enumerate(std.tolist()) if v > 1e-5]
        position = [0, 1, 2, 3, 8, 9]  # cos, sin of both joints; fingertip - target
        out[str(k)] = dict(
            per_dim=per_dim.tolist(),
            per_dim_mean_predictor=constant.tolist(),
            mean_informative=float(per_dim[informative].mean()),
            position_dims=float(per_dim[position].mean()),
            position_dims_mean_predictor=float(constant[position].mean()),
            rows=horizon,
        )
    return out


# ------------------------------------------------------------------------------------------ main
def summary_line(seed: int, setting: str, rec: dict[str, Any]) -> str:
    s = rec["stopping"]
    stops = ", ".join(
        f"{b}: stop {s[b]['stop_epoch']} (weights of epoch {s[b]['restored_epoch']})"
        for b in BASELINES
    )
    curve = rec["per_dim_mean_informative"]
    marks = ", ".join(f"{e}: {curve[e]:.3f}" for e in (10, 25, 50, 100) if e < len(curve))
    return f"seed {seed} {setting}: {stops}; informative-dim MSE at epoch {marks}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[4, 0])
    parser.add_argument("--epochs", type=int, default=100)
    parser.add_argument("--split-seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--runs-root", default="runs/ensemble_early_stopping")
    parser.add_argument("--out", default=None)
    parser.add_argument("--quick", action="store_true", help="3 epochs, 2 rounds, seed 4 only")
    args = parser.parse_args()
    if args.quick:
        args.seeds, args.epochs, args.split_seeds, args.rounds = [4], 3, [0], 2
    out = args.out or (
        "investigations/results/ensemble_early_stopping_quick.json"
        if args.quick
        else "investigations/results/ensemble_early_stopping.json"
    )
    torch.set_num_threads(1)
    report: dict[str, Any] = dict(
        command=command_line(),
        machine=machine_info(),
        target_names=TARGET_NAMES,
        args=vars(args),
        seeds={},
    )
    for seed in args.seeds:
        run = ensure_run(args.runs_root, seed)
        entry: dict[str, Any] = dict(
            round1_of_the_run={
                k: v
                for k, v in torch.load(
                    os.path.join(run, f"checkpoint_{CHECKPOINT_STEPS}.pt"), weights_only=False
                )["loop"]["model_metrics"].items()
                if k in ("nll_epochs", "nll_holdout_best", "holdout_one_step_mse")
            },
            curves={},
            rounds={},
        )
        report["seeds"][str(seed)] = entry
        for normalize in (True, False):
            setting = "standardised_targets" if normalize else "raw_targets"
            for split_seed in args.split_seeds:
                rec = curves(run, normalize, split_seed, args.epochs)
                entry["curves"][f"{setting}/split{split_seed}"] = rec
                print(summary_line(seed, setting, rec), flush=True)
                write_json(report, out)
        for baseline in BASELINES:
            entry["rounds"][baseline] = rounds(run, baseline, args.split_seeds[0], args.rounds)
            write_json(report, out)
    write_json(report, out)


if __name__ == "__main__":
    main()
