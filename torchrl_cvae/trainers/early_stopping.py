"""MBPO's model-fitting rule, shared by the world-model trainers: hold-out split, early stopping.

Janner et al. 2019, "When to Trust Your Model: Model-Based Policy Optimization", arXiv:1906.08253
(MBPO; Chua et al. 2018, arXiv:1805.12114, for the ensemble it trains): split off a hold-out set,
train epoch after epoch, snapshot the weights whenever the hold-out score improves by more than a
relative ``min_improvement``, stop after ``patience`` epochs without improvement, restore the best
snapshot. :func:`fit_with_early_stopping` also accepts a vector score (one entry per ensemble
member): an epoch counts as an improvement when *any* member improves, each member's best score
is tracked separately, and the snapshot is the whole model at the last improving epoch (mbrl-lib's
rule, not MBPO's per-member snapshots; the trainer re-scores the restored weights).
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import torch
from tensordict import TensorDictBase
from torch import nn
from tqdm.auto import tqdm

__all__ = ["FitResult", "fit_with_early_stopping", "holdout_score", "holdout_split"]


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
        best: the best hold-out score (a float, or a float64 tensor of per-member bests).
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
    best, vector = _as_list(score_fn())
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
        current, _ = _as_list(score_fn())
        bar.update(1)
        bar.set_postfix(holdout=f"{sum(current) / len(current):.4g}")
        improved = [(b - c) / max(abs(b), 1e-8) > min_improvement for b, c in zip(best, current)]
        if any(improved):
            best = [c if i else b for b, c, i in zip(best, current, improved)]
            stale = 0
            best_state = copy.deepcopy(module.state_dict())
        else:
            stale += 1
            if stale >= patience:
                break
    bar.close()
    module.load_state_dict(best_state)
    return FitResult(
        epochs=epoch,
        best=torch.tensor(best, dtype=torch.float64) if vector else best[0],
        nonfinite_steps=nonfinite,
    )


def _as_list(score: float | torch.Tensor) -> tuple[list[float], bool]:
    # A score as Python floats (the scalar rule then runs exactly as float arithmetic), and
    # whether it is a vector.
    if isinstance(score, torch.Tensor):
        return [float(v) for v in score.detach().reshape(-1).tolist()], score.ndim > 0
    return [float(score)], False
