import copy
import time

import pytest
import torch
from _helpers import make_tiny_cvae, make_transitions
from tensordict import TensorDict

from torchrl_cvae import CVAE
from torchrl_cvae.trainers import CVAEModelTrainer

METRICS = {
    "elbo_epochs",
    "distill_epochs",
    "nll_epochs",
    "holdout_elbo",
    "holdout_prior_kl",
    "holdout_env_nll",
    "holdout_one_step_mse",
    "holdout_zero_change_mse",
    "holdout_reward_mse",
    "holdout_constant_reward_mse",
    "elbo_holdout_best",
    "distill_holdout_prior_kl",
    "nll_holdout_best",
    "num_train",
    "num_holdout",
    "nonfinite_steps",
    "seconds",
}


def freeze(trainer):
    for optim in (trainer.elbo_optim, trainer.distill_optim, trainer.nll_optim):
        for group in optim.param_groups:
            group["lr"] = 0.0


class TestCVAEModelTrainer:
    def test_metrics_and_split(self):
        trainer = CVAEModelTrainer(make_tiny_cvae(), max_epochs=2)
        metrics = trainer.train(make_transitions((500,)))
        assert set(metrics) == METRICS
        assert metrics["num_holdout"] == 100 and metrics["num_train"] == 400
        assert all(isinstance(v, float) for v in metrics.values())

    def test_holdout_is_capped(self):
        trainer = CVAEModelTrainer(make_tiny_cvae(), max_epochs=1, max_holdout=30)
        assert trainer.train(make_transitions((500,)))["num_holdout"] == 30

    def test_early_stopping_after_patience_epochs_without_improvement(self):
        for metric in ("mse", "loss"):
            trainer = CVAEModelTrainer(
                make_tiny_cvae(), max_epochs=50, patience=3, early_stopping_metric=metric
            )
            freeze(trainer)  # nothing can improve
            metrics = trainer.train(make_transitions((300,)))
            assert metrics["elbo_epochs"] == metrics["distill_epochs"] == metrics["nll_epochs"] == 3

    def test_max_epochs(self):
        trainer = CVAEModelTrainer(make_tiny_cvae(), max_epochs=2, patience=100)
        assert trainer.train(make_transitions((300,)))["elbo_epochs"] == 2

    def test_switches(self):
        trainer = CVAEModelTrainer(
            make_tiny_cvae(), max_epochs=1, distill=False, finetune_nll=False
        )
        metrics = trainer.train(make_transitions((100,)))
        assert "distill_epochs" not in metrics and "nll_epochs" not in metrics

    def test_weights_persist_between_rounds(self):
        cvae = make_tiny_cvae()
        trainer = CVAEModelTrainer(cvae, max_epochs=3)
        data = make_transitions((300,))
        trainer.train(data)
        after_first = copy.deepcopy(cvae.state_dict())
        freeze(trainer)
        trainer.train(data)
        for key, value in cvae.state_dict().items():
            if "normalizer" not in key:  # normalisers are refit on the new split
                torch.testing.assert_close(value, after_first[key], msg=key)
        assert trainer.rounds == 2

    def test_same_seed_same_round(self):
        results = []
        for _ in range(2):
            torch.manual_seed(11)
            cvae = make_tiny_cvae()
            metrics = CVAEModelTrainer(cvae, max_epochs=3).train(make_transitions((200,)))
            metrics.pop("seconds")
            results.append((metrics, cvae.state_dict()))
        assert results[0][0] == results[1][0]
        for key in results[0][1]:
            assert torch.equal(results[0][1][key], results[1][1][key])

    def test_adapt_reduces_mmd_and_moves_only_the_prior(self):
        cvae = make_tiny_cvae()
        trainer = CVAEModelTrainer(cvae, max_epochs=2, batch_size=64, mmd_lr=1e-2)
        real = make_transitions((256,))
        trainer.train(real)
        model = make_transitions((256,)).exclude("next")
        model["observation"] = model["observation"] + 2.0
        encoder, decoder = (copy.deepcopy(m.state_dict()) for m in (cvae.encoder, cvae.decoder))
        prior = copy.deepcopy(cvae.prior.state_dict())
        metrics = trainer.adapt(real, model, steps=60)
        assert metrics["mmd_last"] < 0.5 * metrics["mmd_first"]
        for before, module in ((encoder, cvae.encoder), (decoder, cvae.decoder)):
            for key, value in module.state_dict().items():
                assert torch.equal(value, before[key])
        assert any(not torch.equal(v, prior[k]) for k, v in cvae.prior.state_dict().items())

    def test_non_finite_loss_steps_are_skipped(self):
        cvae = make_tiny_cvae()
        trainer = CVAEModelTrainer(
            cvae, max_epochs=3, patience=10, distill=False, finetune_nll=False
        )
        real_forward = trainer.elbo_loss.forward

        def nan_forward(td):
            out = real_forward(td)
            out["loss_kl"] = out["loss_kl"] * float("nan")
            return out

        trainer.elbo_loss.forward = nan_forward
        before = copy.deepcopy(cvae.state_dict())
        metrics = trainer.train(make_transitions((300,)))  # 240 train rows: 1 batch per epoch
        assert metrics["nonfinite_steps"] == 3 == trainer.nonfinite_steps
        for key, value in cvae.state_dict().items():
            if "normalizer" not in key:
                assert torch.equal(value, before[key]), key

    def test_state_dict_round_trip(self):
        trainer = CVAEModelTrainer(make_tiny_cvae(), max_epochs=1)
        trainer.train(make_transitions((100,)))
        other = CVAEModelTrainer(make_tiny_cvae(), max_epochs=1)
        other.load_state_dict(trainer.state_dict())
        assert other.rounds == 1
        assert (
            other.elbo_optim.state_dict()["state"].keys()
            == trainer.elbo_optim.state_dict()["state"].keys()
        )

    def test_bad_input(self):
        trainer = CVAEModelTrainer(make_tiny_cvae(), max_epochs=1)
        with pytest.raises(
            KeyError, match=r"CVAEModelTrainer.train: missing key \('next', 'reward'\)"
        ):
            trainer.train(make_transitions((100,)).exclude(("next", "reward")))
        with pytest.raises(ValueError, match="at least 2 hold-out and 2 training transitions"):
            trainer.train(make_transitions((5,)))
        with pytest.raises(ValueError, match="max_holdout must be >= 2, got 1"):
            CVAEModelTrainer(make_tiny_cvae(), max_holdout=1)
        with pytest.raises(ValueError, match="early_stopping_metric must be 'mse' or 'loss'"):
            CVAEModelTrainer(make_tiny_cvae(), early_stopping_metric="nll")
        with pytest.raises(ValueError, match="holdout_ratio"):
            CVAEModelTrainer(make_tiny_cvae(), holdout_ratio=1.5)
        with pytest.raises(ValueError, match="steps must be >= 0"):
            trainer.adapt(make_transitions((20,)), make_transitions((20,)), steps=-1)


def collect_inverted_pendulum(num_steps: int) -> TensorDict:
    from torchrl.envs import DoubleToFloat, GymEnv, TransformedEnv

    env = TransformedEnv(GymEnv("InvertedPendulum-v5"), DoubleToFloat())
    env.set_seed(0)
    return env.rollout(num_steps, break_when_any_done=False)  # random policy, auto-resets


def test_learns_inverted_pendulum_dynamics():
    """~5k real random-policy transitions: the env model's hold-out one-step MSE must be tiny next
    to the zero-change predictor's, and its reward error well below the reward's variance.
    Measured (seeds 0, 1): state ratio 5e-4 / 2e-4, reward ratio 0.33 / 0.35, 3-5 s on 2 cores."""
    data = collect_inverted_pendulum(5000)
    start = time.perf_counter()
    metrics = CVAEModelTrainer(CVAE(4, 1)).train(data)
    seconds = time.perf_counter() - start
    ratio = metrics["holdout_one_step_mse"] / metrics["holdout_zero_change_mse"]
    assert ratio < 0.01, metrics
    assert metrics["holdout_reward_mse"] < 0.6 * metrics["holdout_constant_reward_mse"], metrics
    assert seconds < 60, seconds
