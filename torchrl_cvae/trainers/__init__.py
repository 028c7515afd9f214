"""Training routines for the world model."""

from torchrl_cvae.trainers.cvae_model_trainer import CVAEModelTrainer
from torchrl_cvae.trainers.sac_updater import SACUpdater

__all__ = ["CVAEModelTrainer", "SACUpdater"]
