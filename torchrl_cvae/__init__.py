"""torchrl_cvae: model-based RL with a conditional-VAE world model, as TorchRL components."""

__version__ = "0.1.0"
