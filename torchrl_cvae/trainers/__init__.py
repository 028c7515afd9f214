"""Training routines for the world model."""

from torchrl_cvae.trainers.cvae_model_trainer import CVAEModelTrainer

__all__ = ["CVAEModelTrainer"]
