"""Training routines: world-model rounds, model adaptation and policy updates, behind the
contracts of :mod:`torchrl_cvae.trainers.protocols`."""

from torchrl_cvae.trainers.compiled_call import CompiledCall
from torchrl_cvae.trainers.cvae_model_trainer import CVAEModelTrainer
from torchrl_cvae.trainers.ddpg_updater import DDPGUpdater
from torchrl_cvae.trainers.early_stopping import (
    FitResult,
    fit_with_early_stopping,
    holdout_score,
    holdout_split,
)
from torchrl_cvae.trainers.ensemble_model_trainer import EnsembleModelTrainer
from torchrl_cvae.trainers.guarded_update import GuardedUpdater
from torchrl_cvae.trainers.mmd_adapter import MMDAdapter
from torchrl_cvae.trainers.sac_updater import SACUpdater
from torchrl_cvae.trainers.stacked_sac_updater import StackedSACUpdater
from torchrl_cvae.trainers.total_loss import TotalLoss

__all__ = [
    "CVAEModelTrainer",
    "CompiledCall",
    "DDPGUpdater",
    "EnsembleModelTrainer",
    "FitResult",
    "GuardedUpdater",
    "MMDAdapter",
    "SACUpdater",
    "StackedSACUpdater",
    "TotalLoss",
    "fit_with_early_stopping",
    "holdout_score",
    "holdout_split",
]
