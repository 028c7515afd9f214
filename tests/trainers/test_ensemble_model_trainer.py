import copy

import pytest
import torch
from tests._helpers import make_tiny_cvae, make_transitions

from torchrl_cvae.modules import GaussianEnsemble
from torchrl_cvae.trainers import CVAEModelTrainer, EnsembleModelTrainer

OBS, ACT, E = 3, 2, 4
SHARED_METRICS = {
    "nll_epochs",
    "nll_holdout_best",
    "holdout_env_nll",
    "holdout_one_step_mse",
    "holdout_zero_change_mse",
    "holdout_reward_mse",
    "holdout_constant_reward_mse",
    "num_train",
    "num_holdout",
    "nonfinite_steps",
    "seconds",
}
METRICS = SHARED_METRICS | {"holdout_elite_mse"} | {f"holdout_mse_member_{e}" for e in range(E)}


def make_ensemble(**kwargs):
    config = dict(num_members=E, num_elites=2, num_cells=(16, 16), weight_decays=(1e-4,) * 3)
    config.update(kwargs)
    return GaussianEnsemble(OBS, ACT, **config)


def freeze(trainer):
    for group in trainer.optim.param_groups:
        group["lr"] = 0.0


def state_of(module):
    return copy.deepcopy(module.state_dict())


def assert_same_state(a, b, skip_normalizers=False):
    for key, value in a.items():
        if skip_normalizers and "normalizer" in key:
            continue
        assert torch.equal(value, b[key]), key


class TestEnsembleModelTrainer:
    def test_metrics_and_split(self):
        trainer = EnsembleModelTrainer(make_ensemble(), max_epochs=2)
        metrics = trainer.train(make_transitions((500,)))
        assert set(metrics) == METRICS and tuple(metrics) == trainer.metric_keys
        # the same names as the CVAE trainer's where they mean the same
        assert SHARED_METRICS <= set(CVAEModelTrainer(make_tiny_cvae()).metric_keys)
        assert metrics["num_holdout"] == 100 and metrics["num_train"] == 400
        assert all(isinstance(v, float) for v in metrics.values())
        assert (
            EnsembleModelTrainer(make_ensemble(), max_epochs=1, max_holdout=30).train(
                make_transitions((500,))
            )["num_holdout"]
            == 30
        )

    def test_elites_are_the_members_with_the_lowest_holdout_error(self):
        ens = make_ensemble(num_members=6, num_elites=3)
        trainer = EnsembleModelTrainer(ens, max_epochs=3)
        trainer.train(make_transitions((400,)))
        with torch.no_grad():  # spoil members 0, 2 and 5
            for e in (0, 2, 5):
                ens.biases[-1][e] += 3.0
        freeze(trainer)
        metrics = trainer.train(make_transitions((400,)))
        assert sorted(ens.elites.tolist()) == [1, 3, 4]
        errors = torch.tensor([metrics[f"holdout_mse_member_{e}"] for e in range(6)])
        assert ens.elites.tolist() == errors.argsort()[:3].tolist()
        assert metrics["holdout_elite_mse"] == pytest.approx(errors[ens.elites].mean().item())

    def test_bootstrap_indices_fixed_within_a_round_redrawn_next_round(self):
        trainer = EnsembleModelTrainer(make_ensemble(), max_epochs=3, patience=10, batch_size=64)
        epochs = []
        real_epoch_indices = trainer._epoch_indices

        def spy():
            blocks = real_epoch_indices()
            epochs.append(torch.cat(blocks, dim=1))
            return blocks

        trainer._epoch_indices = spy
        data = make_transitions((300,))
        rounds = []
        for _ in range(2):
            epochs.clear()
            trainer.train(data)
            boot = trainer.bootstrap_indices
            assert boot.shape == (E, 240)
            assert len(epochs) == 3
            for epoch in epochs:
                # every epoch visits exactly each member's resample, in a new order
                assert torch.equal(epoch.sort(dim=1).values, boot.sort(dim=1).values)
            assert not torch.equal(epochs[0], epochs[1])
            rounds.append(boot.clone())
        assert not torch.equal(rounds[0], rounds[1])
        assert not torch.equal(rounds[0][0], rounds[0][1])  # members resample independently
        assert rounds[0].unique().numel() < 240  # with replacement

    def test_without_bootstrap_every_member_sees_every_row(self):
        trainer = EnsembleModelTrainer(make_ensemble(), max_epochs=1, bootstrap=False)
        trainer.train(make_transitions((300,)))
        assert torch.equal(trainer.bootstrap_indices, torch.arange(240).expand(E, 240))

    def test_early_stopping_and_max_epochs(self):
        # nothing can improve: MBPO's rule counts the first epoch as an improvement, then 3 more
        trainer = EnsembleModelTrainer(make_ensemble(), max_epochs=50, patience=3)
        freeze(trainer)
        assert trainer.train(make_transitions((300,)))["nll_epochs"] == 4
        trainer = EnsembleModelTrainer(
            make_ensemble(), max_epochs=50, patience=3, early_stopping_baseline="before_training"
        )
        freeze(trainer)
        assert trainer.train(make_transitions((300,)))["nll_epochs"] == 3
        trainer = EnsembleModelTrainer(make_ensemble(), max_epochs=2, patience=100)
        assert trainer.train(make_transitions((300,)))["nll_epochs"] == 2

    @pytest.mark.parametrize("baseline", [None, "first_epoch", "before_training"])
    def test_a_round_on_a_plateau_keeps_its_first_epoch(self, baseline):
        # Steps too small to gain 1 % on the hold-out score: MBPO's rule (the default) keeps the
        # first epoch's weights; comparing with the weights before the round hands them back
        # (the round's training is lost: MBPO's Reacher seed 4 stayed on its plateau that way).
        torch.manual_seed(0)
        ens = make_ensemble()
        rule = {} if baseline is None else dict(early_stopping_baseline=baseline)
        trainer = EnsembleModelTrainer(ens, max_epochs=50, patience=3, **rule)
        for group in trainer.optim.param_groups:
            group["lr"] = 1e-7
        before = state_of(ens)
        metrics = trainer.train(make_transitions((300,)))
        weights = [key for key in before if key.startswith(("weights", "biases"))]
        changed = [not torch.equal(before[key], ens.state_dict()[key]) for key in weights]
        if baseline != "before_training":
            assert metrics["nll_epochs"] == 4 and all(changed)
        else:
            assert metrics["nll_epochs"] == 3 and not any(changed)

    def test_unknown_early_stopping_baseline(self):
        with pytest.raises(ValueError, match="early_stopping_baseline must be one of"):
            EnsembleModelTrainer(make_ensemble(), early_stopping_baseline="initial")

    def test_training_lowers_the_holdout_error(self):
        ens = make_ensemble()
        trainer = EnsembleModelTrainer(ens, max_epochs=1)
        data = make_transitions((1000,))
        first = trainer.train(data)["holdout_elite_mse"]
        trainer.max_epochs = 30
        assert trainer.train(data)["holdout_elite_mse"] < 0.5 * first

    def test_weights_persist_between_rounds(self):
        ens = make_ensemble()
        trainer = EnsembleModelTrainer(ens, max_epochs=3)
        data = make_transitions((300,))
        trainer.train(data)
        after_first = state_of(ens)
        freeze(trainer)
        trainer.train(data)
        assert_same_state(
            {k: v for k, v in after_first.items() if k != "elites"},
            ens.state_dict(),
            skip_normalizers=True,
        )
        assert trainer.rounds == 2

    def test_same_seed_same_round(self):
        results = []
        for _ in range(2):
            torch.manual_seed(11)
            ens = make_ensemble()
            metrics = EnsembleModelTrainer(ens, max_epochs=3).train(make_transitions((200,)))
            metrics.pop("seconds")
            results.append((metrics, state_of(ens)))
        assert results[0][0] == results[1][0]
        assert_same_state(results[0][1], results[1][1])

    def test_resumed_run_is_exact(self):
        data = make_transitions((300,))
        ens = make_ensemble()
        trainer = EnsembleModelTrainer(ens, max_epochs=2)
        trainer.train(data)
        saved = (state_of(ens), copy.deepcopy(trainer.state_dict()), torch.random.get_rng_state())
        expected = trainer.train(data)
        expected_state = state_of(ens)

        other = make_ensemble()
        other.load_state_dict(saved[0])
        resumed = EnsembleModelTrainer(other, max_epochs=2)
        resumed.load_state_dict(saved[1])
        torch.random.set_rng_state(saved[2])
        got = resumed.train(data)
        for metrics in (expected, got):
            metrics.pop("seconds")
        assert got == expected and resumed.rounds == 2
        assert_same_state(expected_state, other.state_dict())

    def test_non_finite_loss_steps_are_skipped(self):
        ens = make_ensemble()
        trainer = EnsembleModelTrainer(ens, max_epochs=3, patience=10)
        real_forward = trainer.loss.forward

        def nan_forward(td):
            out = real_forward(td)
            out["loss_nll"] = out["loss_nll"] * float("nan")
            return out

        trainer.loss.forward = nan_forward
        before = state_of(ens)
        metrics = trainer.train(make_transitions((300,)))  # 240 train rows: 1 batch per epoch
        assert metrics["nonfinite_steps"] == 3 == trainer.nonfinite_steps
        before.pop("elites")
        assert_same_state(before, ens.state_dict(), skip_normalizers=True)

    def test_state_dict_round_trip(self):
        trainer = EnsembleModelTrainer(make_ensemble(), max_epochs=1)
        trainer.train(make_transitions((100,)))
        other = EnsembleModelTrainer(make_ensemble(), max_epochs=1)
        other.load_state_dict(trainer.state_dict())
        assert other.rounds == 1
        assert (
            other.optim.state_dict()["state"].keys() == trainer.optim.state_dict()["state"].keys()
        )

    def test_bad_input_changes_nothing(self):
        ens = make_ensemble()
        trainer = EnsembleModelTrainer(ens, max_epochs=1)
        before = state_of(ens)
        good = make_transitions((100,))
        with pytest.raises(
            KeyError, match=r"EnsembleModelTrainer.train: missing key \('next', 'reward'\)"
        ):
            trainer.train(good.exclude(("next", "reward")))
        with pytest.raises(ValueError, match="must have dtype torch.float32, got torch.float64"):
            trainer.train(good.double())
        bad = good.clone()
        bad["next", "observation"][3, 1] = float("inf")
        with pytest.raises(ValueError, match="1 non-finite"):
            trainer.train(bad)
        bad = good.clone()
        bad["action"] = torch.randn(100, ACT + 1)
        with pytest.raises(ValueError, match=r"'action' must have shape \[\*batch, 2\]"):
            trainer.train(bad)
        with pytest.raises(ValueError, match="at least 2 hold-out and 2 training transitions"):
            trainer.train(make_transitions((5,)))
        with pytest.raises(ValueError, match="needs at least one row"):
            trainer.train(make_transitions((0,)))
        assert_same_state(before, ens.state_dict())
        assert trainer.rounds == 0 and not trainer.optim.state_dict()["state"]

    def test_bad_arguments(self):
        with pytest.raises(ValueError, match="max_holdout must be >= 2"):
            EnsembleModelTrainer(make_ensemble(), max_holdout=1)
        with pytest.raises(ValueError, match="holdout_ratio"):
            EnsembleModelTrainer(make_ensemble(), holdout_ratio=0.0)
        with pytest.raises(ValueError, match="patience must be >= 1"):
            EnsembleModelTrainer(make_ensemble(), patience=0)
        with pytest.raises(ValueError, match="max_epochs must be >= 1 or None"):
            EnsembleModelTrainer(make_ensemble(), max_epochs=0)
        with pytest.raises(TypeError, match="expects a GaussianEnsemble"):
            EnsembleModelTrainer(torch.nn.Linear(1, 1))


def collect_inverted_pendulum(num_steps: int):
    from torchrl.envs import DoubleToFloat, GymEnv, TransformedEnv

    env = TransformedEnv(GymEnv("InvertedPendulum-v5"), DoubleToFloat())
    env.set_seed(0)
    return env.rollout(num_steps, break_when_any_done=False)  # random policy, auto-resets


def test_learns_inverted_pendulum_dynamics():
    """~5k real random-policy transitions (as the CVAE's learning test): the elites' hold-out
    one-step MSE must be tiny next to the zero-change predictor's, and the reward error well below
    the reward's variance. A narrower ensemble than MBPO's 7 x (4 x 200) keeps the test short; the
    work is bounded by 20 epochs. Measured (seeds 0, 1, 2): state ratio 6e-4 / 7e-4 / 5e-4, reward
    ratio 0.36 / 0.34 / 0.34."""
    data = collect_inverted_pendulum(5000)
    ens = GaussianEnsemble(
        4, 1, num_members=4, num_elites=3, num_cells=(64, 64), weight_decays=(2.5e-5, 5e-5, 1e-4)
    )
    metrics = EnsembleModelTrainer(ens, max_epochs=20).train(data)
    ratio = metrics["holdout_one_step_mse"] / metrics["holdout_zero_change_mse"]
    assert ratio < 0.01, metrics
    assert metrics["holdout_reward_mse"] < 0.6 * metrics["holdout_constant_reward_mse"], metrics
