"""torchrl_cvae: model-based RL with a conditional-VAE world model, as TorchRL components."""

__version__ = "0.1.0"

from torchrl_cvae.envs import CVAEWorldModel, EnsembleWorldModel, LearnedModelEnv

# Make `gym.make("torchrl_cvae/Reacher3D-v0")` work after `import torchrl_cvae` (string entry
# point: registering imports no MuJoCo model).
from torchrl_cvae.envs.tasks import register_envs as _register_envs
from torchrl_cvae.modules import CVAE, GaussianEnsemble
from torchrl_cvae.objectives import (
    ELBOLoss,
    EnsembleNLLLoss,
    MMDLoss,
    PriorDistillationLoss,
    WorldModelNLLLoss,
)

_register_envs()

__all__ = [
    "CVAE",
    "CVAEWorldModel",
    "ELBOLoss",
    "EnsembleNLLLoss",
    "EnsembleWorldModel",
    "GaussianEnsemble",
    "LearnedModelEnv",
    "MMDLoss",
    "PriorDistillationLoss",
    "WorldModelNLLLoss",
]
