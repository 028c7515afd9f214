"""The calibration harness: its scores on cases with known answers, the simulator oracle, a run."""

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from tests._helpers import compose_run_config
from tensordict import TensorDict

ROOT = Path(__file__).resolve().parents[2]

from torchrl_cvae.analysis import calibrate_world_model
from torchrl_cvae.pipeline import train as cvae_mbpo
from torchrl_cvae.analysis.calibration_scores import predictive_scores, signal_scores
from torchrl_cvae.pipeline.config import validate
from torchrl_cvae.pipeline.trained_run import load_trained_run

from torchrl_cvae.envs.gym_state import set_gym_env_state


def test_signal_scores_of_perfect_and_reversed_signals():
    error = np.linspace(0.0, 1.0, 50)
    perfect = signal_scores(np.exp(error), error)
    assert perfect["spearman"] == pytest.approx(1.0) and perfect["auroc_worst10"] == 1.0
    # the kept half is errors 0 .. 24/49: mean 12/49, over the mean of all, 1/2
    assert perfect["kept50_error_ratio"] == pytest.approx((12 / 49) / 0.5)
    reversed_ = signal_scores(-error, error)
    assert reversed_["spearman"] == pytest.approx(-1.0) and reversed_["auroc_worst10"] == 0.0
    with pytest.raises(ValueError, match="same length, at least 10"):
        signal_scores(np.zeros(5), np.zeros(5))


def test_predictive_scores_by_hand():
    loc, scale = np.zeros((1, 3)), np.full((1, 3), 2.0)
    truth = np.array([[1.0, -3.0, 5.0]])  # 0.5σ, 1.5σ, 2.5σ away
    scores = predictive_scores(truth, loc, scale)
    assert scores["coverage_1sigma"] == pytest.approx(1 / 3)
    assert scores["coverage_2sigma"] == pytest.approx(2 / 3)
    nll = 0.5 * (0.25 + 2.25 + 6.25) + 3 * (math.log(2.0) + 0.5 * math.log(2 * math.pi))
    assert scores["gaussian_nll"] == pytest.approx(nll)


def test_a_model_that_knows_its_error_scores_as_calibrated():
    # Toy world model: its sample is its mean; the true next state is that mean plus Gaussian
    # noise of a per-sample scale the model reports. Its variance signal must rank the errors,
    # a random signal must not, and its predictive Gaussian must cover 68% / 95%.
    gen = torch.Generator().manual_seed(0)
    n, horizon, d = 4000, 2, 3
    sigma = torch.rand(n, 1, generator=gen) * 2 + 0.1
    mean = torch.randn(n, horizon, d, generator=gen)
    truth = mean + sigma[:, :, None] * torch.randn(n, horizon, d, generator=gen)
    signals = TensorDict(
        variance=sigma.expand(n, horizon) ** 2,
        random=torch.rand(n, horizon, generator=gen),
        predictive=TensorDict(
            loc=mean, scale=sigma[:, :, None].expand(n, horizon, d), batch_size=[n, horizon]
        ),
        batch_size=[n, horizon],
    )
    valid = torch.ones(n, horizon, dtype=torch.bool)
    valid[: n // 2, 1] = False  # half the episodes ended after step 1
    rollout = dict(predicted=mean, signals=signals)
    rows = pd.DataFrame(calibrate_world_model.score_rollout(rollout, truth, valid))
    assert set(rows["k"]) == {1, 2} and rows.loc[rows.k == 2, "n"].eq(n // 2).all()
    variance, random = rows[rows.signal == "variance"], rows[rows.signal == "random"]
    assert (variance["spearman"] > 0.6).all() and (variance["auroc_worst10"] > 0.85).all()
    assert (random["spearman"].abs() < 0.1).all()
    assert (random["auroc_worst10"] - 0.5).abs().max() < 0.1
    # its sample is its mean
    np.testing.assert_allclose(rows["predictive_mean_error"], rows["error_mean"], rtol=1e-6)
    assert rows["coverage_1sigma"].sub(0.683).abs().max() < 0.03
    assert rows["coverage_2sigma"].sub(0.954).abs().max() < 0.02


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "inverted_pendulum" / "cvae_mbpo" / "seed0"
    cfg = compose_run_config(
        "preset=smoke", "task=inverted_pendulum", "total_frames=200", f"run_dir={run}"
    )
    cvae_mbpo.train(validate(cfg))
    return run


@pytest.mark.slow  # trains a run (or runs the command end to end)
def test_the_simulator_oracle_restarts_from_each_start_state(run_dir):
    run = load_trained_run(str(run_dir))
    starts, snapshots = calibrate_world_model.collect_starts(run, num=6, stride=2)
    actions = torch.rand(6, 2, 1) * 2 - 1
    truth, valid = calibrate_world_model.replay(run, snapshots, actions)
    assert valid[:, 0].all() and truth.shape == (6, 2, 4)
    gym_env = run.env.base_env._env  # Gymnasium's own env, stepped without TorchRL
    for i, (obs, snapshot) in enumerate(zip(starts, snapshots)):
        set_gym_env_state(run.env, snapshot)
        # the snapshot is the stored observation's state (InvertedPendulum: qpos, qvel) ...
        state = np.concatenate([gym_env.unwrapped.data.qpos, gym_env.unwrapped.data.qvel])
        np.testing.assert_allclose(state, obs.numpy(), rtol=1e-5, atol=1e-6)
        # ... and the oracle's first step is Gymnasium's step from it
        next_obs = gym_env.step(actions[i, 0].double().numpy())[0]
        np.testing.assert_allclose(truth[i, 0].numpy(), next_obs, rtol=1e-5, atol=1e-6)


@pytest.mark.slow  # trains a run (or runs the command end to end)
def test_the_command_scores_both_families_on_a_run(run_dir, tmp_path):
    calibrate_world_model.main(
        [
            str(run_dir),
            "--starts",
            "15",
            "--horizon",
            "2",
            "--draws",
            "3",
            "--train-other",
            "--max-epochs",
            "2",
            "--out",
            str(tmp_path),
        ]
    )
    table = pd.read_csv(tmp_path / "calibration.csv")
    assert set(table["model"]) == {"cvae", "ensemble"} and set(table["k"]) <= {1, 2}
    cvae_signals = set(table.loc[table.model == "cvae", "signal"])
    assert cvae_signals == {
        "decoder_variance",
        "prior_variance",
        "latent_spread",
        "latent_gjs",
        "encoder_kl",
    }
    assert set(table.loc[table.model == "ensemble", "signal"]) == {
        "disagreement",
        "gjs",
        "aleatoric_variance",
    }
    for name in ("calibration.png", "calibration_scatter.png", "calibration.json"):
        assert (tmp_path / name).exists(), name


def test_bad_arguments_and_model_free_runs_are_refused(tmp_path, capsys):
    with pytest.raises(SystemExit):
        calibrate_world_model.main(["some/run", "--starts", "5"])
    assert "--starts must be at least 10, got 5" in capsys.readouterr().err
    run = tmp_path / "sac"
    cvae_mbpo.train(
        validate(
            compose_run_config(
                "preset=smoke", "algorithm=sac", "total_frames=100", f"run_dir={run}"
            )
        )
    )
    with pytest.raises(SystemExit, match="model-free run"):
        calibrate_world_model.main([str(run), "--out", str(tmp_path)])
