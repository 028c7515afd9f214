"""Evaluation of trained world models: per-sample uncertainty signals, for calibration studies
and rollout gates."""

from torchrl_cvae.evaluation.uncertainty import (
    CVAE_SIGNALS,
    ENSEMBLE_SIGNALS,
    cvae_uncertainty,
    ensemble_uncertainty,
    uncertainty_signal,
)

__all__ = [
    "CVAE_SIGNALS",
    "ENSEMBLE_SIGNALS",
    "cvae_uncertainty",
    "ensemble_uncertainty",
    "uncertainty_signal",
]
