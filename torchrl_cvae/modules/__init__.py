"""Networks of the world models (CVAE, MBPO ensemble): nn.Modules and their TensorDictModules."""

from torchrl_cvae.modules.cvae import CVAE
from torchrl_cvae.modules.ensemble import GaussianEnsemble
from torchrl_cvae.modules.gaussian_mlp import GaussianMLP
from torchrl_cvae.modules.normalizer import Normalizer
from torchrl_cvae.modules.policies import (
    make_ddpg_actor,
    make_ddpg_exploration_policy,
    make_sac_actor,
    make_sac_qvalue,
)

__all__ = [
    "CVAE",
    "GaussianEnsemble",
    "GaussianMLP",
    "Normalizer",
    "make_ddpg_actor",
    "make_ddpg_exploration_policy",
    "make_sac_actor",
    "make_sac_qvalue",
]
