"""t-SNE of a CVAE run's training data and latent features, coloured by the critic's state value.

    python -m torchrl_cvae.analysis.plot_latent_tsne results/paper150/inverted_pendulum/cvae_mbpo/seed0 \
        results/paper150/inverted_pendulum/cvae_no_adapt/seed0 --out results/paper150/figures

One row per run (from its final checkpoint, or ``--checkpoint-name checkpoint_<steps>.pt``):

* the real states of its training data coloured by V(s) (the paper's Fig. 8a);
* the CVAE's latent features of the same transitions, the encoder means of q(z|s,a,Δs,r),
  coloured by V(s) (Fig. 6, 8b);
* those features beside the prior means p(z|s,a) of simulated (s, a) from the model buffer, the
  two feature sets that model adaptation (eq. 10) pulls together, with their MMD² (Fig. 12;
  compare a ``cvae_mbpo`` run with a ``cvae_no_adapt`` one).

V(s) is the smaller critic's Q(s, a) at the policy's deterministic action. The t-SNE is
scikit-learn's (seed and perplexity recorded). The picture's claim, that nearby latent points
have similar values, is also measured without t-SNE: the cross-validated R² of a k-nearest-neighbour
regression of V from the latent features, against the same from the standardised states. All the
numbers go to ``latent_tsne.json`` beside the figure.
"""

from __future__ import annotations

import os

import numpy as np
import torch
from torchrl_cvae.analysis.figure_files import run_figure_parser, save_figure, write_summary
from torchrl_cvae.pipeline.trained_run import TrainedRun, load_trained_run, state_values

from torchrl_cvae import CVAE
from torchrl_cvae.modules.cvae import POSTERIOR_LOC, PRIOR_LOC
from torchrl_cvae.objectives.functional import mmd_rbf
from torchrl_cvae.objectives.mmd import DEFAULT_MMD_BANDWIDTHS


@torch.no_grad()
def latent_features(cvae: CVAE, real, simulated) -> tuple[np.ndarray, np.ndarray | None]:
    """Encoder means of real transitions; prior means of simulated (s, a) (or ``None``)."""
    keys = ["observation", "action", ("next", "observation"), ("next", "reward")]
    real = cvae.encoder(cvae.target(cvae.condition(real.select(*keys))))
    z_real = real.get(POSTERIOR_LOC).numpy()
    if simulated is None:
        return z_real, None
    model = cvae.prior(cvae.condition(simulated.select("observation", "action")))
    return z_real, model.get(PRIOR_LOC).numpy()


def knn_r2(features: np.ndarray, values: np.ndarray, seed: int, k: int = 10) -> float:
    """5-fold cross-validated R² of a k-NN regression of ``values`` from standardised features."""
    from sklearn.model_selection import KFold, cross_val_score
    from sklearn.neighbors import KNeighborsRegressor
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    model = make_pipeline(StandardScaler(), KNeighborsRegressor(n_neighbors=k))
    folds = KFold(5, shuffle=True, random_state=seed)
    return float(cross_val_score(model, features, values, cv=folds, scoring="r2").mean())


def tsne(points: np.ndarray, perplexity: float, seed: int) -> np.ndarray:
    from sklearn.manifold import TSNE

    return TSNE(2, perplexity=perplexity, random_state=seed, init="pca").fit_transform(points)


def analyse(run: TrainedRun, points: int, perplexity: float, seed: int) -> dict:
    """The embeddings and numbers of one run."""
    gen = torch.Generator().manual_seed(seed)
    real = run.real[torch.randperm(run.real.shape[0], generator=gen)[:points]]
    values = state_values(run, real["observation"]).numpy()
    states = real["observation"].numpy()
    out = dict(
        run_dir=run.cfg.run_dir,
        algorithm=run.cfg.algorithm.name,
        env_steps=run.env_steps,
        points=len(real),
        values=values,
        state_embedding=tsne(states, perplexity, seed),
        knn_r2_state=knn_r2(states, values, seed),
    )
    world_model = run.recipe.model_env.world_model if run.recipe.model_env is not None else None
    if not isinstance(world_model, CVAE):
        return out
    simulated = None
    if run.model is not None and run.model.shape[0] > 0:
        simulated = run.model[torch.randperm(run.model.shape[0], generator=gen)[:points]]
    z_real, z_model = latent_features(world_model, real, simulated)
    out |= dict(
        latent_embedding=tsne(z_real, perplexity, seed), knn_r2_latent=knn_r2(z_real, values, seed)
    )
    if z_model is not None:
        joint = tsne(np.concatenate([z_real, z_model]), perplexity, seed)
        bandwidths = torch.tensor(DEFAULT_MMD_BANDWIDTHS, dtype=torch.float32)
        mmd2 = mmd_rbf(
            torch.as_tensor(z_real), torch.as_tensor(z_model), bandwidths, unbiased=False
        )
        out |= dict(joint_embedding=joint, real_points=len(z_real), mmd2_real_vs_model=float(mmd2))
    return out


def plot(results: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(results), 3, figsize=(12, 3.8 * len(results)), squeeze=False)
    for row, r in zip(axes, results):
        name = f"{r['algorithm']} @ {r['env_steps']} steps"
        panels = [
            ("state_embedding", f"{name}: states by V(s)\nkNN R²={r['knn_r2_state']:.2f}"),
            (
                "latent_embedding",
                f"latent (encoder means) by V(s)\nkNN R²={r.get('knn_r2_latent', np.nan):.2f}",
            ),
        ]
        for ax, (key, title) in zip(row, panels):
            if key not in r:  # not a CVAE run: no latent features
                ax.axis("off")
                continue
            sc = ax.scatter(*r[key].T, c=r["values"], s=3, cmap="viridis")
            fig.colorbar(sc, ax=ax, label="V(s)")
            ax.set_title(title, fontsize=9)
        if "joint_embedding" in r:
            n = r["real_points"]
            row[2].scatter(*r["joint_embedding"][:n].T, s=3, label="real: encoder", alpha=0.6)
            row[2].scatter(*r["joint_embedding"][n:].T, s=3, label="simulated: prior", alpha=0.6)
            row[2].legend(fontsize=7, markerscale=3)
            row[2].set_title(
                f"real vs simulated features\nMMD²={r['mmd2_real_vs_model']:.3f}", fontsize=9
            )
        else:
            row[2].axis("off")
        for ax in row:
            ax.set_xticks([])
            ax.set_yticks([])
    fig.tight_layout()
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> None:
    parser = run_figure_parser(__doc__, "latent_tsne")
    parser.add_argument("--checkpoint-name", default="checkpoint.pt")
    parser.add_argument("--points", type=int, default=2000, help="transitions per run")
    parser.add_argument("--perplexity", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    results = []
    for run_dir in args.run_dirs:
        run = load_trained_run(run_dir, os.path.join(run_dir, args.checkpoint_name))
        results.append(analyse(run, args.points, args.perplexity, args.seed))
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, args.name)
    plot(results, path)
    import sklearn

    write_summary(
        path,
        argv,
        tsne=dict(
            library=f"scikit-learn {sklearn.__version__}",
            perplexity=args.perplexity,
            seed=args.seed,
            init="pca",
        ),
        mmd_bandwidths=list(DEFAULT_MMD_BANDWIDTHS),
        runs=[{k: v for k, v in r.items() if not isinstance(v, np.ndarray)} for r in results],
    )
    print(f"wrote {path}.png, .pdf, .json")


if __name__ == "__main__":
    main()
