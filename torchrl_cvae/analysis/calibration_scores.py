"""How well an uncertainty signal tracks a world model's true error: the calibration scores.

Inputs are per-sample arrays for one (model, rollout step k): the signal, the true error, and, for
the predictive Gaussians, the true next state, the predicted mean and scale. The scores:

* ``spearman``: rank correlation of signal and error (scipy);
* ``auroc_worst10``: AUROC of the signal for flagging the samples whose error is in the worst 10%
  (scikit-learn); 0.5 is chance;
* ``kept50_error_ratio``: mean error of the half with the lowest signal over the mean error of all
  ("masking precision": below 1 when the signal keeps the better half);
* ``coverage_1sigma`` / ``coverage_2sigma``: share of (sample, dimension) entries of the true
  next state inside the predictive mean ± 1σ / 2σ (0.683 / 0.954 when calibrated);
* ``gaussian_nll``: the predictive Gaussian's NLL of the true next state, per sample (nats).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["predictive_scores", "signal_scores"]

WORST_FRACTION = 0.1


def signal_scores(signal: np.ndarray, error: np.ndarray) -> dict[str, float]:
    """``spearman``, ``auroc_worst10`` and ``kept50_error_ratio`` of ``signal`` against ``error``.

    Examples:
        >>> error = np.arange(20.0)
        >>> scores = signal_scores(error ** 2, error)  # a monotone signal ranks perfectly
        >>> scores["spearman"], scores["auroc_worst10"], round(scores["kept50_error_ratio"], 3)
        (1.0, 1.0, 0.474)
    """
    from scipy.stats import spearmanr
    from sklearn.metrics import roc_auc_score

    signal, error = np.asarray(signal, dtype=float), np.asarray(error, dtype=float)
    if signal.shape != error.shape or signal.ndim != 1 or len(signal) < 10:
        raise ValueError(
            "signal and error must be 1-d arrays of the same length, at least 10 samples; got "
            f"shapes {signal.shape} and {error.shape}."
        )
    worst = error >= np.quantile(error, 1.0 - WORST_FRACTION)
    auroc = roc_auc_score(worst, signal) if 0 < worst.sum() < len(worst) else math.nan
    kept = np.argsort(signal, kind="stable")[: len(signal) // 2]
    mean_error = error.mean()
    return dict(
        spearman=float(spearmanr(signal, error).statistic),
        auroc_worst10=float(auroc),
        kept50_error_ratio=float(error[kept].mean() / mean_error) if mean_error > 0 else math.nan,
    )


def predictive_scores(truth: np.ndarray, loc: np.ndarray, scale: np.ndarray) -> dict[str, float]:
    """Coverage of the 1σ and 2σ intervals and the NLL of ``truth [N, d]`` under ``N(loc, scale²)``.

    Examples:
        >>> rng = np.random.default_rng(0)
        >>> loc, scale = np.zeros((20000, 2)), np.full((20000, 2), 3.0)
        >>> scores = predictive_scores(rng.normal(0.0, 3.0, (20000, 2)), loc, scale)
        >>> round(scores["coverage_1sigma"], 2), round(scores["coverage_2sigma"], 2)
        (0.68, 0.95)
    """
    truth, loc, scale = (np.asarray(x, dtype=float) for x in (truth, loc, scale))
    if not truth.shape == loc.shape == scale.shape or truth.ndim != 2:
        raise ValueError(
            f"truth, loc and scale must be [N, d] arrays of one shape, got {truth.shape}, "
            f"{loc.shape}, {scale.shape}."
        )
    z = np.abs(truth - loc) / scale
    nll = 0.5 * (z**2 + 2.0 * np.log(scale) + math.log(2.0 * math.pi)).sum(-1)
    return dict(
        coverage_1sigma=float((z <= 1.0).mean()),
        coverage_2sigma=float((z <= 2.0).mean()),
        gaussian_nll=float(nll.mean()),
    )
