"""World-model demo: train the CVAE on real InvertedPendulum-v5 transitions, print hold-out metrics.

Collects ``--steps`` random-policy transitions from the real env, runs one model-training round
(docs/method.md §4: normalisers, ELBO, prior distillation, NLL fine-tuning), reports the hold-out
metrics next to the zero-change predictor, then rolls a random policy out in the learned model.

    python sota_scripts/world_model_demo.py [--steps 5000] [--seed 0] [--early-stopping-metric mse]
        [--out runs/world_model_demo.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import torch
from torchrl.envs import DoubleToFloat, GymEnv, TransformedEnv

from torchrl_cvae import CVAEWorldModel
from torchrl_cvae.envs.termination import inverted_pendulum_termination
from torchrl_cvae.trainers import CVAEModelTrainer


def main() -> None:
    parser = argparse.ArgumentParser(
        description="Train the CVAE world model on InvertedPendulum-v5."
    )
    parser.add_argument("--steps", type=int, default=5000, help="real random-policy transitions")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rollout-horizon", type=int, default=5)
    parser.add_argument("--out", default="runs/world_model_demo.json")
    parser.add_argument(
        "--early-stopping-metric",
        choices=["mse", "loss"],
        default="mse",
        help="hold-out score of early stopping (see CVAEModelTrainer)",
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    args = parser.parse_args()
    if args.steps < 50:
        parser.error(f"--steps must be at least 50, got {args.steps}")
    torch.manual_seed(args.seed)

    real_env = TransformedEnv(GymEnv("InvertedPendulum-v5"), DoubleToFloat())
    real_env.set_seed(args.seed)
    t0 = time.perf_counter()
    data = real_env.rollout(args.steps, break_when_any_done=False)  # random policy, auto-resets
    collect_s = time.perf_counter() - t0

    model_env = CVAEWorldModel.from_env(real_env, termination_fn=inverted_pendulum_termination)
    trainer = CVAEModelTrainer(
        model_env.cvae,
        early_stopping_metric=args.early_stopping_metric,
        progress=not args.no_progress,
    )
    metrics = trainer.train(data)

    start = data[torch.randint(data.shape[0], (1000,))].select("observation")
    with torch.no_grad():  # no policy: uniformly random actions from the action spec
        rollout = model_env.rollout(
            args.rollout_horizon, tensordict=start, break_when_any_done=False, set_state=True
        )
    metrics.update(
        collect_seconds=collect_s,
        model_rollout_terminated_fraction=rollout["next", "terminated"].float().mean().item(),
        one_step_mse_ratio=metrics["holdout_one_step_mse"] / metrics["holdout_zero_change_mse"],
    )

    print(f"InvertedPendulum-v5, {args.steps} random-policy transitions, seed {args.seed}")
    for key, value in metrics.items():
        print(f"  {key:34s} {value:.6g}")
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(dict(args=vars(args), metrics=metrics), f, indent=2)
    print(f"metrics written to {args.out}")


if __name__ == "__main__":
    main()
