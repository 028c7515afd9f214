"""Returns of a zero-action and a uniform-random policy on the paper's six tasks.

These are the floors a learning curve should leave behind. Every episode is capped at the
paper's 150 steps (or ``--max-steps``) with Gymnasium's ``TimeLimit``; terminating tasks
(InvertedPendulum, Hopper) may end earlier. Episode ``i`` of each policy resets with seed
``seed + i``, and the random policy samples from an action space seeded the same way.

Usage::

    python benchmarks/task_returns.py                      # 10 episodes each, seed 0
    python benchmarks/task_returns.py --episodes 3 --tasks hopper reacher3d
"""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

import torchrl_cvae  # registers Reacher3D
from torchrl_cvae.envs.tasks import PAPER_MAX_EPISODE_STEPS, TASKS

DEFAULT_OUTPUT = Path(__file__).parent / "results" / "task_returns.json"


def run_episodes(env_id: str, policy: str, episodes: int, max_steps: int, seed: int) -> dict:
    """Mean, std, and per-episode returns and lengths of ``policy`` ("zero" or "random")."""
    env = gym.make(env_id, max_episode_steps=max_steps)
    returns, lengths = [], []
    for i in range(episodes):
        env.reset(seed=seed + i)
        env.action_space.seed(seed + i)
        total, steps, done = 0.0, 0, False
        while not done:
            if policy == "zero":
                action = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
            else:
                action = env.action_space.sample()
            _, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            steps += 1
            done = terminated or truncated
        returns.append(total)
        lengths.append(steps)
    env.close()
    return {
        "mean": float(np.mean(returns)),
        "std": float(np.std(returns)),
        "mean_length": float(np.mean(lengths)),
        "returns": returns,
        "lengths": lengths,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--max-steps", type=int, default=PAPER_MAX_EPISODE_STEPS)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    parser.add_argument("--output", type=Path, default=DEFAULT_OUTPUT)
    args = parser.parse_args()

    results = {}
    for name in args.tasks:
        spec = TASKS[name]
        results[name] = {
            "env_id": spec.env_id,
            **{
                policy: run_episodes(spec.env_id, policy, args.episodes, args.max_steps, args.seed)
                for policy in ("zero", "random")
            },
        }
        line = [f"{name:18s}"]
        for policy in ("zero", "random"):
            r = results[name][policy]
            line.append(
                f"{policy} {r['mean']:9.1f} ± {r['std']:6.1f} (len {r['mean_length']:5.1f})"
            )
        print("   ".join(line))

    record = {
        "settings": {
            "episodes": args.episodes,
            "max_steps": args.max_steps,
            "seed": args.seed,
            "policies": {
                "zero": "a = 0 every step",
                "random": "a ~ Uniform(action_space), seeded per episode",
            },
        },
        "versions": {
            "python": platform.python_version(),
            "gymnasium": gym.__version__,
            "mujoco": mujoco.__version__,
            "numpy": np.__version__,
            "torchrl_cvae": torchrl_cvae.__version__,
        },
        "tasks": results,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
