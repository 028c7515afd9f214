"""Evaluation of trained world models: per-sample uncertainty signals for calibration studies."""

from torchrl_cvae.evaluation.uncertainty import (
    CVAE_SIGNALS,
    ENSEMBLE_SIGNALS,
    cvae_uncertainty,
    ensemble_uncertainty,
)

__all__ = ["CVAE_SIGNALS", "ENSEMBLE_SIGNALS", "cvae_uncertainty", "ensemble_uncertainty"]
