"""SAC actor and critic builders; they live in :mod:`torchrl_cvae.modules.policies` (with DDPG's).

Kept so that ``from torchrl_cvae.modules.sac_networks import make_sac_actor, make_sac_qvalue``
goes on working.
"""

from torchrl_cvae.modules.policies import make_sac_actor, make_sac_qvalue

__all__ = ["make_sac_actor", "make_sac_qvalue"]
