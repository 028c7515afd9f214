import pytest
import torch
from tensordict import TensorDict
from torch import nn

from torchrl_cvae.trainers import (
    FitResult,
    fit_with_early_stopping,
    holdout_score,
    holdout_split,
)


def scripted_fit(
    scores, *, patience=3, max_epochs=20, min_improvement=0.01, loss=None, **kwargs
):
    """A one-parameter model moved by a constant SGD step each epoch, scored by a script.

    After epoch k the parameter is -k (lr 1, gradient 1), so the restored value tells the epoch.
    With the default baseline the script's first score is that of the weights before training.
    """
    module = nn.Linear(1, 1, bias=False)
    with torch.no_grad():
        module.weight.zero_()
    optim = torch.optim.SGD(module.parameters(), lr=1.0)
    script = iter(scores)
    result = fit_with_early_stopping(
        module,
        optim,
        loss or (lambda batch: module.weight.sum()),
        lambda: [None],  # one batch per epoch
        lambda: next(script),
        max_epochs=max_epochs,
        patience=patience,
        min_improvement=min_improvement,
        **kwargs,
    )
    return result, module.weight.item()


class TestHoldoutSplit:
    def test_sizes_and_disjoint(self):
        data = TensorDict(x=torch.arange(100.0), batch_size=[100])
        train, holdout = holdout_split(data, 0.2, 5000)
        assert (train.shape[0], holdout.shape[0]) == (80, 20)
        assert set(train["x"].tolist()).isdisjoint(holdout["x"].tolist())
        assert holdout_split(data, 0.2, 7)[1].shape[0] == 7

    def test_too_small(self):
        data = TensorDict(x=torch.arange(5.0), batch_size=[5])
        with pytest.raises(ValueError, match="fit needs at least 2 hold-out and 2 training"):
            holdout_split(data, 0.2, 5000, where="fit")


class TestHoldoutScore:
    def test_common_random_numbers_and_untouched_rng(self):
        holdout = TensorDict(x=torch.zeros(10), batch_size=[10])
        torch.manual_seed(0)
        state = torch.random.get_rng_state()
        a = holdout_score(lambda td: torch.randn(td.shape).mean(), holdout, chunk_size=3)
        b = holdout_score(lambda td: torch.randn(td.shape).mean(), holdout, chunk_size=3)
        assert a == b and isinstance(a, float)
        assert torch.equal(torch.random.get_rng_state(), state)

    def test_row_weighted_vector(self):
        holdout = TensorDict(x=torch.arange(5.0), batch_size=[5])
        score = holdout_score(
            lambda td: torch.stack([td["x"].mean(), -td["x"].mean()]), holdout, chunk_size=2
        )
        assert score.dtype == torch.float64
        torch.testing.assert_close(score, torch.tensor([2.0, -2.0], dtype=torch.float64))


class TestFitWithEarlyStopping:
    def test_stops_after_patience_and_restores_the_best(self):
        # epoch 1 improves; epoch 2 by less than 1 %; then worse: stop after 3 stale epochs
        result, weight = scripted_fit([10.0, 5.0, 4.99, 6.0, 7.0, 8.0, 9.0])
        assert result == FitResult(epochs=4, best=5.0, nonfinite_steps=0)
        assert weight == -1.0  # the weights after epoch 1

    def test_max_epochs(self):
        result, weight = scripted_fit([10.0 - k for k in range(10)], max_epochs=3)
        assert result.epochs == 3 and result.best == 7.0 and weight == -3.0

    def test_no_epoch_cap(self):
        scores = [100.0 / 2**k for k in range(30)] + [1e9] * 10
        result, weight = scripted_fit(scores, max_epochs=None, patience=2)
        assert result.epochs == 31 and weight == -29.0

    def test_nothing_improves(self):
        result, weight = scripted_fit([1.0] * 10)
        assert result.epochs == 3 and weight == 0.0

    def test_nan_score_is_no_improvement(self):
        result, weight = scripted_fit([1.0, 0.5, float("nan"), float("nan"), float("nan")])
        assert result.epochs == 4 and weight == -1.0

    def test_nonfinite_steps_are_skipped_and_counted(self):
        result, weight = scripted_fit(
            [1.0] * 10, loss=lambda batch: torch.tensor(float("nan"), requires_grad=True)
        )
        assert result.nonfinite_steps == 3 and weight == 0.0

    def test_vector_score_any_member_improving_resets_patience(self):
        # member 0 improves at epoch 1 only, member 1 at epochs 1-3
        scores = [
            torch.tensor([10.0, 10.0]),
            torch.tensor([5.0, 9.0]),
            torch.tensor([6.0, 8.0]),
            torch.tensor([6.0, 7.0]),
            torch.tensor([9.0, 7.0]),
            torch.tensor([9.0, 7.0]),
            torch.tensor([9.0, 7.0]),
        ]
        result, weight = scripted_fit(scores, patience=3)
        assert result.epochs == 6
        torch.testing.assert_close(result.best, torch.tensor([5.0, 7.0], dtype=torch.float64))
        assert weight == -3.0  # snapshot of the last epoch in which a member improved

    def test_negative_scores_improve_relative_to_their_magnitude(self):
        # an NLL below 0: -10 -> -10.05 is 0.5 % (not enough), -10.05 -> -10.2 is 2 % of |-10|
        result, weight = scripted_fit([-10.0, -10.05, -10.2, -10.2, -10.2, -10.2])
        assert result == FitResult(epochs=5, best=-10.2, nonfinite_steps=0)
        assert weight == -2.0

    def test_plateau_before_training_baseline_discards_the_fit(self):
        # the weights before training score 1.0; every epoch is better, but by less than 1 %:
        # the fit stops after 3 epochs and hands back the weights it started from
        result, weight = scripted_fit([1.0, 0.995, 0.992, 0.991], baseline="before_training")
        assert result == FitResult(epochs=3, best=1.0, nonfinite_steps=0)
        assert weight == 0.0

    def test_plateau_first_epoch_baseline_keeps_the_first_epoch(self):
        # MBPO's rule: the bests start at inf, so epoch 1 (0.995) is an improvement; epochs 2-4
        # gain less than 1 % on it: stop after epoch 4 with epoch 1's weights
        result, weight = scripted_fit([0.995, 0.992, 0.991, 0.990], baseline="first_epoch")
        assert result == FitResult(epochs=4, best=0.995, nonfinite_steps=0)
        assert weight == -1.0

    def test_first_epoch_baseline_later_improvements_count_from_epoch_one(self):
        # epoch 2 gains 20 % on epoch 1, epoch 3 0.25 % on epoch 2: epoch 2's weights
        result, weight = scripted_fit([5.0, 4.0, 3.99, 6.0, 6.0], baseline="first_epoch")
        assert result == FitResult(epochs=5, best=4.0, nonfinite_steps=0)
        assert weight == -2.0

    def test_first_epoch_baseline_vector_score(self):
        scores = [
            torch.tensor([2.0, 3.0]),  # epoch 1 sets both bests
            torch.tensor([2.5, 2.0]),  # member 1 improves (33 %)
            torch.tensor([1.99, 1.99]),  # member 0 by 0.5 %, member 1 by 0.5 %: stale
            torch.tensor([3.0, 3.0]),
            torch.tensor([3.0, 3.0]),
        ]
        result, weight = scripted_fit(scores, baseline="first_epoch")
        assert result.epochs == 5 and weight == -2.0
        torch.testing.assert_close(result.best, torch.tensor([2.0, 2.0], dtype=torch.float64))

    def test_first_epoch_baseline_nonfinite_scores(self):
        # a NaN first epoch sets no best; the first finite score (epoch 2) beats inf
        result, weight = scripted_fit([float("nan"), 1.0, 1.0, 1.0, 1.0], baseline="first_epoch")
        assert result == FitResult(epochs=5, best=1.0, nonfinite_steps=0) and weight == -2.0
        # no finite score at all: the weights before training come back, the best stays inf
        result, weight = scripted_fit([float("nan")] * 3, baseline="first_epoch")
        assert result == FitResult(epochs=3, best=float("inf"), nonfinite_steps=0)
        assert weight == 0.0

    def test_first_epoch_baseline_does_not_score_before_training(self):
        calls = []
        scripted_fit(iter(lambda: calls.append(1) or 1.0, None), baseline="first_epoch")
        assert len(calls) == 4  # epochs 1-4 (1 + patience), none before the first

    def test_unknown_baseline(self):
        with pytest.raises(ValueError, match="baseline must be one of"):
            scripted_fit([1.0], baseline="initial")

    def test_real_model_fits(self):
        torch.manual_seed(0)
        net = nn.Linear(2, 1)
        x = torch.randn(256, 2)
        y = x @ torch.tensor([[2.0], [-1.0]])
        optim = torch.optim.Adam(net.parameters(), lr=0.05)
        result = fit_with_early_stopping(
            net,
            optim,
            lambda i: (net(x[i]) - y[i]).pow(2).mean(),
            lambda: torch.randperm(256).split(32),
            lambda: (net(x) - y).pow(2).mean().item(),
            max_epochs=200,
            patience=5,
            min_improvement=0.01,
        )
        assert result.best < 1e-3 and result.epochs < 200
        assert (net(x) - y).pow(2).mean().item() == pytest.approx(result.best)
