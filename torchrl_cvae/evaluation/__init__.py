"""Evaluation of trained world models: per-sample uncertainty signals, for calibration studies
and rollout gates."""

from torchrl_cvae.evaluation.uncertainty import (
    CVAE_GATE_SIGNAL,
    CVAE_SIGNALS,
    ENSEMBLE_GATE_SIGNAL,
    ENSEMBLE_SIGNALS,
    cvae_uncertainty,
    ensemble_uncertainty,
    uncertainty_signal,
)

__all__ = [
    "CVAE_GATE_SIGNAL",
    "CVAE_SIGNALS",
    "ENSEMBLE_GATE_SIGNAL",
    "ENSEMBLE_SIGNALS",
    "cvae_uncertainty",
    "ensemble_uncertainty",
    "uncertainty_signal",
]
