"""Reacher fingertip trajectories relative to the target, at several training times (Fig. 7).

    python -m torchrl_cvae.analysis.plot_reacher_trajectories results/paper150/reacher/mbpo/seed0 \
        results/paper150/reacher/cvae_mbpo/seed0 --out results/paper150/figures

One panel per run (three a row): for each checkpoint the run kept (``keep_checkpoints_at``, files
``checkpoint_<steps>.pt``), the fingertip's path relative to the target (Reacher-v5's observation
[8:10]) over one deterministic episode, one colour per training time, the same colour for the same
time in every panel, the target at the origin. Every panel's episode starts from the same state:
the evaluation env's first reset (seed = the run's seed + 10,000, as in training's evaluations),
so runs with the same seed share it. Beside the figure, ``reacher_trajectories.json`` holds, per
run and checkpoint, over ``--episodes`` episodes: the final distance, the return, and the first
step within ``--radius`` of the target (the paper's "reaches the target sooner"), with the
episodes that never get there counted.
"""

from __future__ import annotations

import glob
import os
import re

import numpy as np
import torch
from torchrl_cvae.analysis.figure_files import run_figure_parser, save_figure, write_summary
from torchrl_cvae.pipeline.factories import make_env
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl_cvae.pipeline.trained_run import load_trained_run

FINGERTIP_TO_TARGET = slice(8, 10)  # Reacher-v5 observation: fingertip - target, (x, y)


def kept_checkpoints(run_dir: str) -> list[tuple[int, str]]:
    """``(env_steps, path)`` of the run's ``checkpoint_<steps>.pt`` files, by steps."""
    found = []
    for path in glob.glob(os.path.join(run_dir, "checkpoint_*.pt")):
        match = re.fullmatch(r"checkpoint_(\d+)\.pt", os.path.basename(path))
        if match:
            found.append((int(match.group(1)), path))
    if not found:
        raise SystemExit(
            f"{run_dir} has no checkpoint_<steps>.pt: run it with keep_checkpoints_at=[...]"
        )
    return sorted(found)


@torch.no_grad()
def episodes(run_dir: str, checkpoint: str, n: int, radius: float) -> dict:
    run = load_trained_run(run_dir, checkpoint)
    if run.cfg.task.name != "reacher":
        raise SystemExit(f"{run_dir} is a {run.cfg.task.name} run; this figure is Reacher's")
    env = make_env(run.cfg, run.cfg.seed + 10_000, torch.device("cpu"))
    paths, finals, returns, reached = [], [], [], []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for i in range(n):
            env.set_seed(run.cfg.seed + 10_000 + i)
            rollout = env.rollout(10**6, policy=run.recipe.policy, break_when_any_done=True)
            first = rollout["observation"][:1, FINGERTIP_TO_TARGET]
            xy = torch.cat([first, rollout["next", "observation"][:, FINGERTIP_TO_TARGET]]).numpy()
            distance = np.linalg.norm(xy, axis=-1)
            within = np.flatnonzero(distance < radius)
            paths.append(xy)
            finals.append(float(distance[-1]))
            returns.append(float(rollout["next", "reward"].sum()))
            reached.append(int(within[0]) if len(within) else None)
    env.close()
    hit = [r for r in reached if r is not None]
    return dict(
        env_steps=run.env_steps,
        path=paths[0],
        final_distance_mean=float(np.mean(finals)),
        return_mean=float(np.mean(returns)),
        steps_to_radius=reached,
        reached=f"{len(hit)}/{n}",
        steps_to_radius_mean_of_reached=float(np.mean(hit)) if hit else None,
    )


def plot(runs: dict[str, list[dict]], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    times = sorted({c["env_steps"] for checkpoints in runs.values() for c in checkpoints})
    colours = dict(zip(times, plt.cm.plasma(np.linspace(0.0, 0.85, len(times)))))
    cols = min(3, len(runs))  # three panels a row: one row per seed for three algorithms
    rows = -(-len(runs) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 4.0 * rows), squeeze=False)
    for ax in axes.flat[len(runs) :]:
        ax.axis("off")
    for ax, (name, checkpoints) in zip(axes.flat, runs.items()):
        for c in checkpoints:
            ax.plot(*c["path"].T, color=colours[c["env_steps"]], lw=1.2, label=f"{c['env_steps']}")
            ax.plot(*c["path"][0], "o", color=colours[c["env_steps"]], ms=3)
        ax.plot(0, 0, "k*", ms=12, label="target")
        ax.set(title=name, xlabel="fingertip - target, x", ylabel="y", aspect="equal")
        ax.legend(title="env steps", fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> None:
    parser = run_figure_parser(__doc__, "reacher_trajectories")
    parser.add_argument("--episodes", type=int, default=5, help="per checkpoint, for the numbers")
    parser.add_argument("--radius", type=float, default=0.02, help="'at the target' (metres)")
    args = parser.parse_args(argv)
    runs = {}
    for run_dir in args.run_dirs:
        name = "/".join(os.path.normpath(run_dir).split(os.sep)[-2:])  # algorithm/seedN
        runs[name] = [
            episodes(run_dir, ckpt, args.episodes, args.radius)
            for _, ckpt in kept_checkpoints(run_dir)
        ]
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, args.name)
    plot(runs, path)
    write_summary(
        path,
        argv,
        radius=args.radius,
        episodes=args.episodes,
        runs={
            name: [{k: v for k, v in c.items() if k != "path"} for c in checkpoints]
            for name, checkpoints in runs.items()
        },
    )
    print(f"wrote {path}.png, .pdf, .json")


if __name__ == "__main__":
    main()
