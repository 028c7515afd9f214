"""Dyna with a TorchRL collector: TD3 learns from a world model's imagined transitions.

    python examples/dyna_collector.py --task inverted_pendulum --model cvae --out dyna.json

The world model is trained once on random real steps, its start-state source. A ``Collector``
drives it as it would a real env: ``--branches`` branches side by side, each restarted from a
real state when it terminates or when a ``StepCounter`` truncates it after ``--horizon`` steps.
A ``TensorDictReplayBuffer`` feeds TorchRL's ``TD3Loss`` (``SoftUpdate`` targets); the actor is
then evaluated in the real env.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import DoubleToFloat, GymEnv, StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, AdditiveGaussianModule, TanhModule, ValueOperator
from torchrl.objectives import SoftUpdate, TD3Loss

from torchrl_cvae import CVAEWorldModel, EnsembleWorldModel
from torchrl_cvae.envs import get_task, get_termination_fn
from torchrl_cvae.trainers import CVAEModelTrainer, EnsembleModelTrainer


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", choices=["inverted_pendulum", "reacher"], default="inverted_pendulum")
    p.add_argument("--model", choices=["cvae", "ensemble"], default="cvae")
    for flag, default, note in [
        ("--seed", 0, ""),
        ("--real-steps", 2000, "random real steps"),
        ("--episode-steps", 150, ""),
        ("--model-epochs", 50, "cap per model-training phase"),
        ("--branches", 50, "imagined branches side by side"),
        ("--horizon", 5, "steps before a branch restarts"),
        ("--frames-per-batch", 500, ""),
        ("--imagined-frames", 50_000, ""),
        ("--updates-per-batch", 50, ""),
        ("--batch-size", 256, ""),
        ("--eval-episodes", 3, ""),
        ("--width", 256, "hidden width of the actor and critics (two layers)"),
    ]:
        p.add_argument(flag, type=type(default), default=default, help=note or None)
    p.add_argument("--out", help="write the report here as JSON")
    return p.parse_args(argv)


def make_world_model(args, real_env, start_states):
    termination_fn = get_termination_fn(get_task(args.task).termination)
    batch_size = [args.branches]  # the branches side by side
    kwargs = dict(termination_fn=termination_fn, start_states=start_states, batch_size=batch_size)
    if args.model == "cvae":
        model_env = CVAEWorldModel.from_env(real_env, **kwargs)
        return model_env, CVAEModelTrainer(model_env.cvae, max_epochs=args.model_epochs)
    model_env = EnsembleWorldModel.from_env(real_env, **kwargs)
    return model_env, EnsembleModelTrainer(model_env.ensemble, max_epochs=args.model_epochs)


def make_td3(args, obs_dim, action_spec):
    act_dim = action_spec.shape[-1]

    def mlp(inputs, outputs):
        return MLP(in_features=inputs, out_features=outputs, num_cells=[args.width] * 2)

    actor = TensorDictSequential(
        TensorDictModule(mlp(obs_dim, act_dim), in_keys=["observation"], out_keys=["param"]),
        TanhModule(in_keys=["param"], out_keys=["action"], spec=action_spec),
    )
    qvalue = ValueOperator(mlp(obs_dim + act_dim, 1), in_keys=["observation", "action"])
    loss = TD3Loss(actor, qvalue, action_spec=action_spec)
    loss.make_value_estimator(gamma=0.99)
    # Gaussian exploration noise, active under the collector's ExplorationType.RANDOM
    noise = AdditiveGaussianModule(spec=action_spec, sigma_init=0.1, sigma_end=0.1)
    return actor, TensorDictSequential(actor, noise), loss


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parse_args(argv)
    torch.manual_seed(args.seed)
    base = GymEnv(get_task(args.task).env_id, max_episode_steps=args.episode_steps)
    real_env = TransformedEnv(base, DoubleToFloat())
    real_env.set_seed(args.seed)

    # 1. A world model trained once on random real steps, which are also its start states.
    real = real_env.rollout(args.real_steps, break_when_any_done=False).rename(None)
    model_env, trainer = make_world_model(args, real_env, start_states=real)
    model_metrics = trainer.train(real)
    model_env.set_seed(args.seed)
    imagined_env = TransformedEnv(model_env, StepCounter(max_steps=args.horizon))

    # 2. TD3 on imagined data: a collector over the world model feeds a replay buffer.
    actor, explore, loss = make_td3(args, model_env.observation_dim, real_env.action_spec)
    target_update = SoftUpdate(loss, tau=0.005)
    optim = torch.optim.Adam(loss.parameters(), lr=3e-4)  # target weights are buffers
    buffer = TensorDictReplayBuffer(
        storage=LazyTensorStorage(args.imagined_frames), batch_size=args.batch_size
    )
    collector = Collector(
        imagined_env,
        explore,
        frames_per_batch=args.frames_per_batch,
        total_frames=args.imagined_frames,
        auto_register_policy_transforms=False,
    )  # the policy needs none
    updates, frames, restarts, batch_shape = 0, 0, 0, None
    for batch in collector:
        batch_shape = list(batch.shape)  # [branches, steps]
        frames += batch.numel()
        restarts += int(batch["next", "done"].sum())  # terminated or truncated: a new real start
        buffer.extend(batch.reshape(-1))
        for _ in range(args.updates_per_batch):
            losses = loss(buffer.sample())
            update_actor = updates % 2 == 0  # TD3's delayed actor and target updates
            # The actor loss reads detached critic weights, so one backward serves both; without
            # it the actor's grads stay None and Adam leaves the actor as it is.
            optim.zero_grad()
            (losses["loss_qvalue"] + (losses["loss_actor"] if update_actor else 0.0)).backward()
            optim.step()
            if update_actor:
                target_update.step()
            updates += 1
        print(
            f"imagined frames {frames:6d}  loss_qvalue {losses['loss_qvalue'].item():.3f}  "
            f"loss_actor {losses['loss_actor'].item():.3f}",
            flush=True,
        )
    collector.shutdown()

    # 3. The actor, without exploration noise, in the real env.
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        eval_returns = [
            real_env.rollout(args.episode_steps, actor)["next", "reward"].sum().item()
            for _ in range(args.eval_episodes)
        ]
    real_env.close()
    report = {
        "command": shlex.join(["python", "examples/dyna_collector.py", *argv]),
        "seed": args.seed,
        "config": vars(args),
        "real_steps": real.numel(),
        "imagined_frames": frames,
        "collector_batch_shape": batch_shape,
        "branch_restarts": restarts,
        "td3_updates": updates,
        "eval_returns": eval_returns,
        "model_one_step_mse": float(model_metrics["holdout_one_step_mse"]),
        "model_zero_change_mse": float(model_metrics["holdout_zero_change_mse"]),
    }
    print(
        f"collector batches {batch_shape}, {restarts} branch restarts, {updates} TD3 updates; "
        f"real returns {[round(r, 2) for r in eval_returns]}"
    )
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(report, indent=1))
    return report


if __name__ == "__main__":
    main()
