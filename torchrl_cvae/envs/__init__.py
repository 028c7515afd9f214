"""Environments: the CVAE world model as a TorchRL env, and the paper's tasks."""

from torchrl_cvae.envs.cvae_world_model import CVAEWorldModel
from torchrl_cvae.envs.learned_model_env import LearnedModelEnv, TerminationFn, never_terminates

__all__ = ["CVAEWorldModel", "LearnedModelEnv", "TerminationFn", "never_terminates"]
