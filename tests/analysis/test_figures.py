"""The analysis figures on real (tiny) runs: trained-run loading, t-SNE, trajectories, prior KL."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from tests._helpers import compose_run_config

ROOT = Path(__file__).resolve().parents[2]

from torchrl_cvae.pipeline import train as cvae_mbpo
from torchrl_cvae.analysis import plot_latent_tsne
from torchrl_cvae.analysis import plot_learning_curves
from torchrl_cvae.analysis import plot_prior_kl
from torchrl_cvae.analysis import plot_reacher_trajectories
from torchrl_cvae.analysis.figure_files import seeds_label
from torchrl_cvae.pipeline.config import validate
from torchrl_cvae.pipeline.trained_run import load_trained_run, state_values


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    for algorithm in ("cvae_mbpo", "ddpg"):
        cfg = compose_run_config(
            "preset=smoke",
            "task=reacher",
            f"algorithm={algorithm}",
            "total_frames=200",
            "keep_checkpoints_at=[100,200]",
            f"run_dir={root}/reacher/{algorithm}/seed0",
        )
        cvae_mbpo.train(validate(cfg))
    return root / "reacher"


@pytest.mark.slow  # trains a run (or runs the command end to end)
def test_a_kept_checkpoint_loads_with_its_data_and_critic(runs):
    run = load_trained_run(
        str(runs / "cvae_mbpo" / "seed0"), str(runs / "cvae_mbpo/seed0/checkpoint_100.pt")
    )
    assert run.env_steps == 100 and run.real.shape == (100,) and run.model.shape[0] > 0
    final = load_trained_run(str(runs / "cvae_mbpo" / "seed0"))
    assert final.env_steps == 200 and final.real.shape == (200,)
    obs = final.real["observation"][:7]
    values = state_values(final, obs)
    assert values.shape == (7,) and torch.isfinite(values).all()
    assert not torch.equal(values, state_values(run, obs))  # other weights, other values
    ddpg = load_trained_run(str(runs / "ddpg" / "seed0"))  # one critic, no world model
    assert ddpg.model is None and state_values(ddpg, obs).shape == (7,)


def test_knn_r2_is_high_for_a_smooth_value_and_low_for_noise():
    gen = np.random.default_rng(0)
    x = gen.normal(size=(400, 3))
    assert plot_latent_tsne.knn_r2(x, np.sin(x[:, 0]) + x[:, 1], seed=0) > 0.8
    assert plot_latent_tsne.knn_r2(x, gen.normal(size=400), seed=0) < 0.1


@pytest.mark.slow  # trains a run (or runs the command end to end)
def test_tsne_figure_and_numbers(runs, tmp_path):
    plot_latent_tsne.main(
        [
            str(runs / "cvae_mbpo/seed0"),
            str(runs / "ddpg/seed0"),
            "--out",
            str(tmp_path),
            "--points",
            "60",
            "--perplexity",
            "10",
        ]
    )
    for ext in ("png", "pdf"):
        assert (tmp_path / f"latent_tsne.{ext}").stat().st_size > 1000
    summary = json.loads((tmp_path / "latent_tsne.json").read_text())
    assert summary["tsne"]["perplexity"] == 10 and summary["tsne"]["seed"] == 0
    cvae, ddpg = summary["runs"]
    assert cvae["points"] == 60 and cvae["mmd2_real_vs_model"] >= 0
    assert cvae["knn_r2_latent"] <= 1 and cvae["knn_r2_state"] <= 1
    assert "knn_r2_latent" not in ddpg and "mmd2_real_vs_model" not in ddpg


@pytest.mark.slow  # trains a run (or runs the command end to end)
def test_trajectories_from_the_kept_checkpoints(runs, tmp_path):
    plot_reacher_trajectories.main(
        [
            str(runs / "cvae_mbpo/seed0"),
            str(runs / "ddpg/seed0"),
            "--out",
            str(tmp_path),
            "--episodes",
            "2",
        ]
    )
    summary = json.loads((tmp_path / "reacher_trajectories.json").read_text())
    for name in ("cvae_mbpo/seed0", "ddpg/seed0"):
        checkpoints = summary["runs"][name]
        assert [c["env_steps"] for c in checkpoints] == [100, 200]
        assert all(
            len(c["steps_to_radius"]) == 2 and c["final_distance_mean"] > 0 for c in checkpoints
        )
    assert (tmp_path / "reacher_trajectories.png").stat().st_size > 1000
    # the same seed: every panel's episode starts from the same state
    starts = [
        plot_reacher_trajectories.episodes(
            str(runs / a / "seed0"), str(runs / a / "seed0/checkpoint_100.pt"), 1, 0.02
        )["path"][0]
        for a in ("cvae_mbpo", "ddpg")
    ]
    np.testing.assert_array_equal(*starts)


def test_trajectories_need_kept_checkpoints(tmp_path):
    with pytest.raises(
        SystemExit, match="has no checkpoint_<steps>.pt: run it with keep_checkpoints_at"
    ):
        plot_reacher_trajectories.kept_checkpoints(str(tmp_path))


@pytest.mark.slow  # trains a run (or runs the command end to end)
def test_prior_kl_figure_from_the_csv(runs, tmp_path):
    plot_prior_kl.main([str(runs), "--out", str(tmp_path)])
    assert (tmp_path / "prior_kl_reacher.png").stat().st_size > 1000
    summary = json.loads((tmp_path / "prior_kl_reacher.json").read_text())
    assert summary["command"].endswith(f" {runs} --out {tmp_path}")  # argv[0]: pytest here
    (algorithm,) = summary["algorithms"]  # ddpg has no prior
    csv = pd.read_csv(runs / "cvae_mbpo/seed0/metrics.csv").dropna(subset=[plot_prior_kl.COLUMN])
    kl = summary["algorithms"]["cvae_mbpo"]
    assert kl["last"]["0"] == dict(
        env_steps=int(csv.env_steps.iloc[-1]), kl=pytest.approx(csv[plot_prior_kl.COLUMN].iloc[-1])
    )
    assert kl["mean_min"] == pytest.approx(csv[plot_prior_kl.COLUMN].min())
    assert kl["last_mean"] == pytest.approx(csv[plot_prior_kl.COLUMN].iloc[-1])
    with pytest.raises(SystemExit, match="has model/distill_holdout_prior_kl"):
        plot_prior_kl.main([str(runs / "ddpg"), "--out", str(tmp_path)])


def test_learning_curves_summary_from_synthetic_csvs(tmp_path):
    returns = {"seed0": [10.0, 150.0, 150.0], "seed1": [10.0, 50.0, 145.0]}
    for seed, values in returns.items():
        (tmp_path / "algo" / seed).mkdir(parents=True)
        (tmp_path / "algo" / seed / "metrics.csv").write_text(
            "env_steps,eval/return_mean,wall_time\n"
            + "".join(f"{250 * (i + 1)},{v},{10.0 * (i + 1)}\n" for i, v in enumerate(values))
        )
    out = tmp_path / "curves.png"
    plot_learning_curves.main([str(tmp_path / "algo"), "--out", str(out), "--threshold", "140"])
    assert out.stat().st_size > 1000
    (entry,) = json.loads((tmp_path / "curves_summary.json").read_text()).values()
    assert entry["mean"] == [10.0, 100.0, 147.5]
    assert entry["first_env_steps_mean_reaches_threshold"] == 750
    assert entry["per_seed_first_env_steps"] == {"seed0": 500, "seed1": 750}
    assert entry["wall_time_s"] == {"seed0": 30.0, "seed1": 30.0}
    assert [seeds_label(n) for n in (1, 3)] == ["1 seed", "3 seeds"]
