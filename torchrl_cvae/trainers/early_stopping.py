"""MBPO's model-fitting rule, shared by the world-model trainers: hold-out split, early stopping.

Janner et al. 2019, "When to Trust Your Model: Model-Based Policy Optimization", arXiv:1906.08253
(MBPO; Chua et al. 2018, arXiv:1805.12114, for the ensemble it trains): split off a hold-out set,
train epoch after epoch, snapshot the weights whenever the hold-out score improves by more than a
relative ``min_improvement``, stop after ``patience`` epochs without improvement, restore the best
snapshot. :func:`fit_with_early_stopping` also accepts a vector score (one entry per ensemble
member): an epoch counts as an improvement when *any* member improves, each member's best score
is tracked separately, and the snapshot is the whole model at the last improving epoch (mbrl-lib's
rule, not MBPO's per-member snapshots; the trainer re-scores the restored weights).

What the first epoch is compared with (``baseline``): MBPO starts every member's best at 1e10, so
the first epoch always counts as an improvement and a round never hands back the weights it
started from (``"first_epoch"``, the ensemble trainer's rule). ``"before_training"`` compares with
the score of the weights before the fit and restores those weights when no epoch beats them by
``min_improvement``: a model on a plateau of the hold-out score (per-epoch gains below 1 %) then
discards every round's training and cannot leave it (``investigations/ensemble_early_stopping.py``:
MBPO's Reacher seed 4). The CVAE trainer keeps ``"before_training"``, the rule its runs used.
"""

from __future__ import annotations

import copy
import itertools
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import torch
from tensordict import TensorDictBase
from torch import nn
from tqdm.auto import tqdm

__all__ = [
    "BASELINES",
    "FitResult",
    "fit_with_early_stopping",
    "holdout_score",
    "holdout_split",
]

#: What the first epoch's score is compared with, see :func:`fit_with_early_stopping`.
BASELINES = ("before_training", "first_epoch")


def holdout_split(
    data: TensorDictBase, holdout_ratio: float, max_holdout: int, *, where: str = "train"
) -> tuple[TensorDictBase, TensorDictBase]:
    """Random ``(train, holdout)`` split of ``data [N]``: ``min(⌊ratio·N⌋, max_holdout)`` held out.

    Draws one ``torch.randperm(N)`` from the global generator. Raises ``ValueError`` unless both
    parts get at least 2 transitions.

    Examples:
        >>> from tensordict import TensorDict
        >>> data = TensorDict(x=torch.arange(10.0), batch_size=[10])
        >>> train, holdout = holdout_split(data, 0.2, 5)
        >>> train.shape, holdout.shape
        (torch.Size([8]), torch.Size([2]))
    """
    n_holdout = min(int(holdout_ratio * data.shape[0]), max_holdout)
    if data.shape[0] - n_holdout < 2 or n_holdout < 2:
        raise ValueError(
            f"{where} needs at least 2 hold-out and 2 training transitions (holdout_ratio="
            f"{holdout_ratio}, max_holdout={max_holdout}), got {data.shape[0]} transitions in all."
        )
    perm = torch.randperm(data.shape[0], device=data.device)
    return data[perm[n_holdout:]], data[perm[:n_holdout]]


@torch.no_grad()
def holdout_score(
    score_fn: Callable[[TensorDictBase], torch.Tensor],
    holdout: TensorDictBase,
    *,
    chunk_size: int = 4096,
) -> float | torch.Tensor:
    """Row-weighted mean of ``score_fn(chunk)`` over ``holdout``, with common random numbers.

    ``score_fn`` returns a scalar or a vector (one score per member) for a chunk of rows. It runs
    under a forked RNG seeded with 0, so a stochastic score (a sampled latent, say) sees the same
    noise at every call (early stopping then compares weights, not draws) and the caller's random
    stream is left untouched. Returns a ``float`` for a scalar score, a float64 tensor otherwise.

    Examples:
        >>> from tensordict import TensorDict
        >>> holdout = TensorDict(x=torch.arange(6.0), batch_size=[6])
        >>> holdout_score(lambda td: td["x"].mean(), holdout, chunk_size=4)
        2.5
    """
    devices = (
        [holdout.device] if holdout.device is not None and holdout.device.type == "cuda" else []
    )
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(0)
        total: list[float] | None = None
        scalar = True
        for chunk in holdout.split(chunk_size):
            value = score_fn(chunk)
            scalar = value.ndim == 0
            weighted = [v * chunk.shape[0] for v in value.detach().reshape(-1).tolist()]
            total = weighted if total is None else [t + w for t, w in zip(total, weighted)]
    means = [t / holdout.shape[0] for t in total]
    return means[0] if scalar else torch.tensor(means, dtype=torch.float64)


@dataclass
class FitResult:
    """What :func:`fit_with_early_stopping` reports.

    Attributes:
        epochs: epochs run.
        best: the best hold-out score (a float, or a float64 tensor of per-member bests); with
            ``baseline="first_epoch"``, ``inf`` for an entry no epoch gave a finite score.
        nonfinite_steps: optimiser steps skipped because the loss was not finite.
    """

    epochs: int
    best: float | torch.Tensor
    nonfinite_steps: int


def fit_with_early_stopping(
    module: nn.Module,
    optimizer: torch.optim.Optimizer,
    loss_fn: Callable[[Any], torch.Tensor],
    epoch_batches: Callable[[], Iterable[Any]],
    score_fn: Callable[[], float | torch.Tensor],
    *,
    max_epochs: int | None,
    patience: int,
    min_improvement: float,
    baseline: str = "before_training",
    progress: bool = False,
    desc: str = "model",
) -> FitResult:
    """Train ``module`` until its hold-out score stops improving; restore the best weights.

    Each epoch takes one optimiser step per batch of ``epoch_batches()``, on ``loss_fn(batch)``; a
    non-finite loss skips its step (the weights stay finite) and is counted. Then ``score_fn()``
    (lower is better: a float, or a vector with one score per ensemble member) is compared with the
    best so far: entry ``i`` improves when ``(best_i - score_i) / max(|best_i|, 1e-8) >
    min_improvement``. Any improvement resets the patience counter and snapshots
    ``module.state_dict()``; ``patience`` epochs in a row without one, or ``max_epochs`` (``None``:
    no cap, as in MBPO), end the fit, and the last snapshot is loaded back.

    ``baseline`` sets the best scores the first epoch meets: ``"before_training"`` (default)
    scores the weights before the first epoch, and they are the first snapshot, so a fit in which
    no epoch beats them by ``min_improvement`` restores them and keeps none of its training;
    ``"first_epoch"`` starts every best at ``inf`` (MBPO's 1e10), so any finite score of the first
    epoch improves and the fit keeps at least the first epoch's weights (the weights before it are
    restored only when no epoch scores a finite value).

    Examples:
        >>> net = nn.Linear(1, 1)
        >>> x = torch.linspace(-1, 1, 64)[:, None]
        >>> y = 3 * x
        >>> optim = torch.optim.Adam(net.parameters(), lr=0.1)
        >>> result = fit_with_early_stopping(
        ...     net, optim, lambda i: (net(x[i]) - y[i]).pow(2).mean(),
        ...     lambda: torch.randperm(64).split(16), lambda: (net(x) - y).pow(2).mean().item(),
        ...     max_epochs=100, patience=3, min_improvement=0.01)
        >>> result.best < 0.01
        True
    """
    if baseline not in BASELINES:
        raise ValueError(f"baseline must be one of {BASELINES}, got {baseline!r}.")
    # first_epoch: the bests are set (to inf) once the first score shows how many there are.
    unset = baseline == "first_epoch"
    best, vector = (None, False) if unset else _as_list(score_fn())
    best_state = copy.deepcopy(module.state_dict())
    stale = nonfinite = 0
    epochs = range(1, max_epochs + 1) if max_epochs is not None else itertools.count(1)
    bar = tqdm(total=max_epochs, desc=desc, disable=not progress, leave=False)
    epoch = 0
    for epoch in epochs:
        for batch in epoch_batches():
            loss = loss_fn(batch)
            if not torch.isfinite(loss):  # skip the step, keep the weights finite
                nonfinite += 1
                continue
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
        current, is_vector = _as_list(score_fn())
        if best is None:
            best, vector = [math.inf] * len(current), is_vector
        bar.update(1)
        bar.set_postfix(holdout=f"{sum(current) / len(current):.4g}")
        improved = [_improves(b, c, min_improvement, unset) for b, c in zip(best, current)]
        if any(improved):
            best = [c if i else b for b, c, i in zip(best, current, improved)]
            stale = 0
            best_state = copy.deepcopy(module.state_dict())
        else:
            stale += 1
            if stale >= patience:
                break
    bar.close()
    if best is None:  # no epoch ran (max_epochs=0)
        best, vector = _as_list(score_fn())
    module.load_state_dict(best_state)
    return FitResult(
        epochs=epoch,
        best=torch.tensor(best, dtype=torch.float64) if vector else best[0],
        nonfinite_steps=nonfinite,
    )


def _improves(best: float, current: float, min_improvement: float, unset: bool) -> bool:
    # Relative improvement over |best| (a score may be negative: an NLL; a NaN never improves).
    # With unset (the first_epoch baseline) a best of inf is one no epoch has set yet: any finite
    # score beats it.
    if unset and best == math.inf:
        return math.isfinite(current)
    return (best - current) / max(abs(best), 1e-8) > min_improvement


def _as_list(score: float | torch.Tensor) -> tuple[list[float], bool]:
    # A score as Python floats (the scalar rule then runs exactly as float arithmetic), and
    # whether it is a vector.
    if isinstance(score, torch.Tensor):
        return [float(v) for v in score.detach().reshape(-1).tolist()], score.ndim > 0
    return [float(score)], False
