"""PETS-style model-predictive control: TorchRL's CEM (or MPPI) planner on a learned world model.

    python examples/planning_mpc.py --task inverted_pendulum --model cvae --seed 0 --out mpc.json

Random real steps, then a collector acts in the real env with the planner; the world model is
retrained on all real data (its start-state source) every ``--retrain-every`` real steps. After
the budget, the planner plays ``--eval-episodes`` episodes in a fresh real env. The report holds
the returns, seed, config, command and the planner's seconds per real step. The planner's
defaults fit a CPU; PETS plans 25-30 steps ahead with 400-500 candidates and 5 iterations.
"""

from __future__ import annotations

import argparse
import json
import shlex
import socket
import sys
import time
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import Compose, DoubleToFloat, GymEnv, RewardSum, TransformedEnv
from torchrl.modules import CEMPlanner, MPPIPlanner
from torchrl.objectives.value import TDLambdaEstimator

from torchrl_cvae import CVAEWorldModel, EnsembleWorldModel
from torchrl_cvae.envs import get_task, get_termination_fn
from torchrl_cvae.pipeline.provenance import git_commit, package_versions
from torchrl_cvae.trainers import CVAEModelTrainer, EnsembleModelTrainer


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", choices=["inverted_pendulum", "reacher"], default="inverted_pendulum")
    p.add_argument("--model", choices=["cvae", "ensemble"], default="cvae")
    p.add_argument("--planner", choices=["cem", "mppi"], default="cem")
    for flag, default, note in [
        ("--seed", 0, ""),
        ("--real-steps", 1500, "the budget of real steps"),
        ("--random-steps", 300, "random real steps first"),
        ("--retrain-every", 150, "real steps between retrains"),
        ("--episode-steps", 150, ""),
        ("--eval-episodes", 2, ""),
        ("--horizon", 15, ""),
        ("--candidates", 200, ""),
        ("--top-k", 20, ""),
        ("--iterations", 3, "planner optimisation steps"),
        ("--temperature", 0.1, "MPPI: exp(temperature x return) must stay finite"),
        ("--max-epochs", 50, "cap per model-training phase"),
    ]:
        p.add_argument(flag, type=type(default), default=default, help=note or None)
    p.add_argument("--out", help="write the report here as JSON")
    args = p.parse_args(argv)
    if args.real_steps % args.retrain_every or args.random_steps % args.retrain_every:
        p.error("--real-steps and --random-steps must be multiples of --retrain-every")
    if not 0 < args.random_steps < args.real_steps:
        p.error("need 0 < --random-steps < --real-steps")
    return args


def make_real_env(task, episode_steps, seed):
    base = GymEnv(get_task(task).env_id, max_episode_steps=episode_steps)
    env = TransformedEnv(base, Compose(DoubleToFloat(), RewardSum()))
    env.set_seed(seed)
    return env


def make_world_model(args, real_env, start_states):
    termination_fn = get_termination_fn(get_task(args.task).termination)
    # validate_inputs=False: the planner's rollouts are the hot path
    kwargs = dict(termination_fn=termination_fn, start_states=start_states, validate_inputs=False)
    if args.model == "cvae":
        model_env = CVAEWorldModel.from_env(real_env, **kwargs)
        return model_env, CVAEModelTrainer(model_env.cvae, max_epochs=args.max_epochs)
    model_env = EnsembleWorldModel.from_env(real_env, **kwargs)
    return model_env, EnsembleModelTrainer(model_env.ensemble, max_epochs=args.max_epochs)


def make_planner(args, model_env):
    sizes = (args.horizon, args.iterations, args.candidates, args.top_k)
    if args.planner == "cem":
        return CEMPlanner(model_env, *sizes)
    # A zero value: MPPI weighs each candidate by its TD(λ) return inside the model.
    zero = TensorDictModule(lambda obs: 0 * obs[..., :1], ["observation"], ["state_value"])
    estimator = TDLambdaEstimator(gamma=0.99, lmbda=0.95, value_network=zero)
    return MPPIPlanner(model_env, estimator, args.temperature, *sizes)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parse_args(argv)
    torch.manual_seed(args.seed)
    real_env = make_real_env(args.task, args.episode_steps, args.seed)
    real_data = TensorDictReplayBuffer(storage=LazyTensorStorage(args.real_steps))
    model_env, trainer = make_world_model(args, real_env, start_states=real_data)
    model_env.set_seed(args.seed)
    planner = make_planner(args, model_env)
    clock = {"seconds": 0.0, "calls": 0}

    def plan(td):  # the planner, timed: its seconds per real step
        start = time.perf_counter()
        td = planner(td)
        clock["seconds"] += time.perf_counter() - start
        clock["calls"] += 1
        return td

    def real_batches():  # lazy: the collector starts once the model has been trained
        # random actions first; a rollout that goes on after done resets the env as needed
        yield real_env.rollout(args.random_steps, break_when_any_done=False)
        planned, every = args.real_steps - args.random_steps, args.retrain_every
        collector = Collector(real_env, plan, frames_per_batch=every, total_frames=planned)
        clock.update(seconds=0.0, calls=0)  # the collector ran the planner once, for its keys
        yield from collector
        collector.shutdown()

    episodes, steps = [], 0
    for batch in real_batches():
        steps += batch.numel()
        done = batch["next", "done"].squeeze(-1)
        for ret in batch["next", "episode_reward"][done].squeeze(-1).tolist():
            episodes.append({"real_steps": steps, "return": ret})
        keys = ["observation", "action", ("next", "observation"), ("next", "reward")]
        real_data.extend(batch.select(*keys).rename(None))  # a rollout names its dim "time"
        metrics = trainer.train(real_data[:])  # PETS: retrain on all real data
        last = episodes[-1]["return"] if episodes else float("nan")
        print(
            f"real steps {steps:5d}  episodes {len(episodes):3d}  last return {last:8.2f}  "
            f"one-step mse {metrics['holdout_one_step_mse']:.2e}",
            flush=True,
        )

    eval_env = make_real_env(args.task, args.episode_steps, args.seed + 1000)
    with torch.no_grad():
        eval_returns = [
            eval_env.rollout(args.episode_steps, plan)["next", "reward"].sum().item()
            for _ in range(args.eval_episodes)
        ]
    eval_env.close()
    report = {
        "command": shlex.join(["python", "examples/planning_mpc.py", *argv]),
        "seed": args.seed,
        "eval_seed": args.seed + 1000,
        "config": vars(args),
        "real_steps": steps,
        "eval_returns": eval_returns,
        "train_episodes": episodes,
        "planning_calls": clock["calls"],
        "planning_seconds_per_step": clock["seconds"] / max(clock["calls"], 1),
        "torch_threads": torch.get_num_threads(),
        "code": dict(zip(("commit", "dirty"), git_commit(str(Path(__file__).parent)))),
        "versions": package_versions(),
        "host": socket.gethostname(),
        "final_model_metrics": {k: float(v) for k, v in metrics.items()},
    }
    print(
        f"eval returns {[round(r, 2) for r in eval_returns]}  planning "
        f"{report['planning_seconds_per_step']:.4f} s per real step"
    )
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(report, indent=1))
    return report


if __name__ == "__main__":
    main()
