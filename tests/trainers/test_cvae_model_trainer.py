import copy

import pytest
import torch
from tests._helpers import make_tiny_cvae, make_transitions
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

    def test_metric_keys_are_what_train_returns(self):
        for flags in (dict(), dict(distill=False), dict(finetune_nll=False)):
            trainer = CVAEModelTrainer(make_tiny_cvae(), max_epochs=1, **flags)
            assert set(trainer.train(make_transitions((100,)))) == set(trainer.metric_keys)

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

    @pytest.mark.parametrize(
        "corrupt, message",
        [
            (
                lambda td: td.double(),
                "'observation' must have dtype torch.float32, got torch.float64",
            ),
            (
                lambda td: td.set("action", td["action"].long()),
                "'action' must have dtype torch.float32, got torch.int64",
            ),
            (
                lambda td: td.set(("next", "reward"), td["next", "reward"].double()),
                r"\('next', 'reward'\) must have dtype torch.float32, got torch.float64",
            ),
            (
                lambda td: td.set("observation", td["observation"][:, None].expand(-1, 2, -1)),
                r"'observation' has batch shape \[100, 2\], expected \[100\]",
            ),
            (
                lambda td: td.set(("next", "observation"), td["next", "observation"] / 0.0),
                r"\('next', 'observation'\) holds \d+ non-finite",
            ),
        ],
        ids=["float64", "int_action", "float64_reward", "extra_dim", "non_finite"],
    )
    def test_bad_data_is_refused_before_any_state_change(self, corrupt, message):
        cvae = make_tiny_cvae()
        trainer = CVAEModelTrainer(cvae, max_epochs=1)
        before = copy.deepcopy(cvae.state_dict())
        with pytest.raises(ValueError, match="CVAEModelTrainer.train: " + message):
            trainer.train(corrupt(make_transitions((100,))))
        for key, value in cvae.state_dict().items():  # normalisers included
            assert torch.equal(value, before[key]), key
        assert trainer.rounds == 0 and not trainer.elbo_optim.state_dict()["state"]


def collect_inverted_pendulum(num_steps: int) -> TensorDict:
    from torchrl.envs import DoubleToFloat, GymEnv, TransformedEnv

    env = TransformedEnv(GymEnv("InvertedPendulum-v5"), DoubleToFloat())
    env.set_seed(0)
    return env.rollout(num_steps, break_when_any_done=False)  # random policy, auto-resets


def test_learns_inverted_pendulum_dynamics():
    """~5k real random-policy transitions: the env model's hold-out one-step MSE must be tiny next
    to the zero-change predictor's, and its reward error well below the reward's variance.
    Measured (torch.manual_seed 0, 1): state ratio 5e-4 / 1.6e-3, reward ratio 0.35 / 0.26; the
    phases stopped early, after 10 / 29-60 / 7 epochs."""
    data = collect_inverted_pendulum(5000)
    # The budget is work, not time: at most 3 phases x 100 epochs x 4000 training transitions.
    metrics = CVAEModelTrainer(CVAE(4, 1), max_epochs=100).train(data)
    ratio = metrics["holdout_one_step_mse"] / metrics["holdout_zero_change_mse"]
    assert ratio < 0.01, metrics
    assert metrics["holdout_reward_mse"] < 0.6 * metrics["holdout_constant_reward_mse"], metrics
