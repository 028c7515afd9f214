"""Networks of the CVAE world model: plain nn.Modules and their TensorDictModule assembly."""

from torchrl_cvae.modules.cvae import CVAE
from torchrl_cvae.modules.gaussian_mlp import GaussianMLP
from torchrl_cvae.modules.normalizer import Normalizer
from torchrl_cvae.modules.sac_networks import make_sac_actor, make_sac_qvalue

__all__ = ["CVAE", "GaussianMLP", "Normalizer", "make_sac_actor", "make_sac_qvalue"]
