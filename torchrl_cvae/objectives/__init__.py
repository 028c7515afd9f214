"""Losses of the world models (CVAE: paper eqs. 7-10; MBPO ensemble) and their functional math."""

from torchrl_cvae.objectives.elbo import ELBOLoss
from torchrl_cvae.objectives.ensemble_nll import EnsembleNLLLoss
from torchrl_cvae.objectives.functional import (
    DEFAULT_MMD_BANDWIDTHS,
    gaussian_kl,
    gaussian_nll,
    geometric_js,
    mmd_rbf,
    rbf_kernel,
)
from torchrl_cvae.objectives.mmd import MMDLoss
from torchrl_cvae.objectives.prior_distillation import PriorDistillationLoss
from torchrl_cvae.objectives.transition_keys import TransitionKeys
from torchrl_cvae.objectives.world_model_nll import WorldModelNLLLoss

__all__ = [
    "DEFAULT_MMD_BANDWIDTHS",
    "ELBOLoss",
    "EnsembleNLLLoss",
    "MMDLoss",
    "PriorDistillationLoss",
    "TransitionKeys",
    "WorldModelNLLLoss",
    "gaussian_kl",
    "gaussian_nll",
    "geometric_js",
    "mmd_rbf",
    "rbf_kernel",
]
