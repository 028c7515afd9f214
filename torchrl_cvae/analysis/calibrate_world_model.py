"""Calibration harness: is a world model's uncertainty high where the model is wrong?

    python -m torchrl_cvae.analysis.calibrate_world_model results/paper150/reacher/cvae_mbpo/seed1 \
        --train-other --out results/paper150/calibration

For each trained run (its latest ``checkpoint.pt``):

1. start states: the run's policy (sampling, as in training) acts in the real env; every
   ``--stride``-th state is kept together with its MuJoCo state (``get_gym_env_state``);
2. the world model rolls each start out ``--horizon`` steps, the policy acting on the model's own
   states; every step records the model's sampled next state and its uncertainty signals
   (:mod:`torchrl_cvae.evaluation`) at the model's (s, a);
3. the simulator is reset to each start's MuJoCo state and replays the same actions: the true
   next states. The true error of step k is the mean squared error over the state dimensions
   (real units) of the model's sample (what enters the model buffer; ``predictive_mean_error``
   is the same for the predictive mean); steps after the real episode ended are left out;
4. every signal is scored against the error at each k (``calibration_scores``).

``--train-other`` also trains the other model family (an ensemble for a CVAE run, a CVAE for an
ensemble run) on the run's real buffer with the library's default sizes and trainer, and scores it
on the same start states, so that the CVAE's signals meet the ensemble's references. Written:
``<name>.csv`` (run × model × signal × k), ``<name>.png/.pdf`` (Spearman and AUROC against k),
``<name>_scatter.png/.pdf`` (true error against each signal at k = 1 and k = H) and
``<name>.json`` (the command and settings).
"""

from __future__ import annotations

import os

import torch
from torchrl_cvae.analysis.calibration_scores import predictive_scores, signal_scores
from torchrl_cvae.analysis.figure_files import run_figure_parser, save_figure, write_summary
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp
from torchrl_cvae.pipeline.trained_run import TrainedRun, load_trained_run

from torchrl_cvae import CVAE, GaussianEnsemble
from torchrl_cvae.envs.gym_state import get_gym_env_state, set_gym_env_state
from torchrl_cvae.evaluation import cvae_uncertainty, ensemble_uncertainty
from torchrl_cvae.trainers import CVAEModelTrainer, EnsembleModelTrainer


@torch.no_grad()
def collect_starts(run: TrainedRun, num: int, stride: int) -> tuple[torch.Tensor, list]:
    """``num`` real states visited by the run's policy, every ``stride``-th, with MuJoCo states."""
    env, observations, snapshots = run.env, [], []
    td = env.reset()
    with set_exploration_type(ExplorationType.RANDOM):
        for t in range(num * stride):
            if t % stride == 0:
                observations.append(td["observation"].clone())
                snapshots.append(get_gym_env_state(env))
            td = env.step(run.recipe.policy(td))
            td = env.reset() if td["next", "done"].any() else step_mdp(td)
    return torch.stack(observations), snapshots


def model_step(model, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """The model's sampled next state (as its rollouts sample it)."""
    if isinstance(model, CVAE):
        td = TensorDict(observation=observation, action=action, batch_size=observation.shape[:1])
        return model.step_module(td)["prediction", "observation"]
    return model.predict(observation, action)[0]


def signals_of(model, observation: torch.Tensor, action: torch.Tensor, draws: int) -> TensorDict:
    if isinstance(model, CVAE):
        return cvae_uncertainty(model, observation, action, num_draws=draws)
    return ensemble_uncertainty(model, observation, action)


@torch.no_grad()
def model_rollout(model, policy, starts: torch.Tensor, horizon: int, draws: int) -> dict:
    """Predicted states, actions and signals, ``[N, H, ...]``, the policy acting on the model."""
    obs, predicted, actions, signals = starts, [], [], []
    with set_exploration_type(ExplorationType.RANDOM):
        for _ in range(horizon):
            action = policy(TensorDict(observation=obs, batch_size=obs.shape[:1]))["action"]
            signals.append(signals_of(model, obs, action, draws))
            obs = model_step(model, obs, action)
            predicted.append(obs)
            actions.append(action)
    return dict(
        predicted=torch.stack(predicted, 1),
        actions=torch.stack(actions, 1),
        signals=torch.stack(signals, 1),
    )


@torch.no_grad()
def replay(run: TrainedRun, snapshots: list, actions: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """True next states ``[N, H, d]`` of the simulator from each snapshot under ``actions``, and
    ``valid [N, H]`` (False after the real episode ended)."""
    base = run.env.base_env  # the plain GymEnv: no step counter or episode sums to carry
    num, horizon = actions.shape[:2]
    truth = torch.zeros(num, horizon, run.env.observation_spec["observation"].shape[-1])
    valid = torch.zeros(num, horizon, dtype=torch.bool)
    for i, snapshot in enumerate(snapshots):
        set_gym_env_state(run.env, snapshot)
        for k in range(horizon):
            td = base.step(TensorDict(action=actions[i, k].to(base.action_spec.dtype)))
            truth[i, k] = td["next", "observation"].float()
            valid[i, k] = True
            if td["next", "done"].any():
                break
    return truth, valid


def train_other(run: TrainedRun, max_epochs: int | None) -> CVAE | GaussianEnsemble:
    """The other model family, trained on the run's real buffer (one round, default sizes)."""
    obs_dim = run.real["observation"].shape[-1]
    act_dim = run.real["action"].shape[-1]
    epochs = {} if max_epochs is None else dict(max_epochs=max_epochs)
    if isinstance(run.recipe.model_env.world_model, CVAE):
        model = GaussianEnsemble(obs_dim, act_dim)
        EnsembleModelTrainer(model, **epochs).train(run.real)
    else:
        model = CVAE(obs_dim, act_dim)
        CVAEModelTrainer(model, **epochs).train(run.real)
    return model


def score_rollout(rollout: dict, truth: torch.Tensor, valid: torch.Tensor) -> list[dict]:
    """One row per (signal, k): the signal scores, plus the predictive Gaussian's per k."""
    error = (rollout["predicted"] - truth).pow(2).mean(-1)
    signals = rollout["signals"]
    rows = []
    for k in range(truth.shape[1]):
        keep = valid[:, k]
        if int(keep.sum()) < 10:
            break
        pred = signals[:, k][keep]["predictive"]
        base = dict(k=k + 1, n=int(keep.sum()), error_mean=float(error[keep, k].mean()))
        # the predictive mean's error: the sample's error less the model's own sampling noise
        base["predictive_mean_error"] = float((pred["loc"] - truth[keep, k]).pow(2).mean())
        base.update(predictive_scores(truth[keep, k], pred["loc"], pred["scale"]))
        for name in (key for key in signals.keys() if key != "predictive"):
            scores = signal_scores(signals[name][keep, k].numpy(), error[keep, k].numpy())
            rows.append(dict(signal=name, **base, **scores))
    return rows


def plot(table, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = table.groupby(["task", "model", "signal"])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for (task, model, signal), rows in groups:
        style = "-" if model == "cvae" else "--"
        for ax, column in zip(axes, ("spearman", "auroc_worst10")):
            ax.plot(rows["k"], rows[column], style, marker="o", ms=3, label=f"{task} {signal}")
    axes[0].set(xlabel="rollout step k", ylabel="Spearman ρ(signal, true error)")
    axes[1].set(xlabel="rollout step k", ylabel="AUROC, worst 10% of errors")
    axes[1].axhline(0.5, color="grey", lw=0.8)
    axes[1].legend(fontsize=6, ncol=2, title="solid: CVAE, dashed: ensemble", title_fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)


def plot_scatter(points: dict, path: str) -> None:
    """True error against each signal, per sample, at k = 1 and k = H: one panel per signal."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = 4
    rows = -(-len(points) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.0 * rows), squeeze=False)
    for ax, ((task, model, signal), by_k) in zip(axes.flat, points.items()):
        for k, (values, errors) in by_k.items():
            ax.scatter(values, errors, s=3, alpha=0.4, label=f"k = {k}")
        ax.set(xscale="log", yscale="log", title=f"{task}: {model} {signal}", xlabel="signal")
        ax.set_ylabel("true squared error")
        ax.title.set_fontsize(8)
        ax.legend(fontsize=6, markerscale=3)
    for ax in axes.flat[len(points) :]:
        ax.axis("off")
    fig.tight_layout()
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> None:
    import pandas as pd

    parser = run_figure_parser(__doc__, "calibration")
    parser.add_argument("--starts", type=int, default=500, help="start states per run")
    parser.add_argument("--stride", type=int, default=3, help="real steps between start states")
    parser.add_argument("--horizon", type=int, default=10, help="H: rollout steps scored")
    parser.add_argument("--draws", type=int, default=8, help="K latent draws of the CVAE signals")
    parser.add_argument("--train-other", action="store_true", help="also score the other family")
    parser.add_argument("--max-epochs", type=int, default=None, help="cap for --train-other")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    for name, least in (("starts", 10), ("stride", 1), ("horizon", 1), ("draws", 2)):
        if getattr(args, name) < least:
            parser.error(f"--{name} must be at least {least}, got {getattr(args, name)}")
    rows, points = [], {}
    for run_dir in args.run_dirs:
        torch.manual_seed(args.seed)
        run = load_trained_run(run_dir)
        if not run.recipe.has_world_model:
            raise SystemExit(f"{run_dir} is a model-free run ({run.cfg.algorithm.name})")
        run.env.set_seed(args.seed)
        starts, snapshots = collect_starts(run, args.starts, args.stride)
        models = [run.recipe.model_env.world_model]
        if args.train_other:
            models.append(train_other(run, args.max_epochs))
        for model in models:
            rollout = model_rollout(model, run.recipe.policy, starts, args.horizon, args.draws)
            truth, valid = replay(run, snapshots, rollout["actions"])
            family = "cvae" if isinstance(model, CVAE) else "ensemble"
            error = (rollout["predicted"] - truth).pow(2).mean(-1)
            for name in (key for key in rollout["signals"].keys() if key != "predictive"):
                points[(run.cfg.task.name, family, name)] = {
                    k + 1: (rollout["signals"][name][valid[:, k], k], error[valid[:, k], k])
                    for k in sorted({0, args.horizon - 1})
                }
            for row in score_rollout(rollout, truth, valid):
                trained = "run" if model is models[0] else "trained_on_run_data"
                rows.append(dict(run=run_dir, task=run.cfg.task.name, model=family, **row))
                rows[-1]["model_source"] = trained
        run.env.close()
    table = pd.DataFrame(rows)
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, args.name)
    table.to_csv(f"{path}.csv", index=False, float_format="%.4g")
    plot(table, path)
    plot_scatter(points, f"{path}_scatter")
    write_summary(path, argv, **{k: v for k, v in vars(args).items() if k != "run_dirs"})
    print(table[table.k == 1].to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    print(f"wrote {path}.csv, .png, .pdf, .json")


if __name__ == "__main__":
    main()
