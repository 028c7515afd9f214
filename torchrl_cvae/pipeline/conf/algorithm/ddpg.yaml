# @package _global_
# Model-free DDPG (Lillicrap et al. 2016): deterministic actor, Gaussian exploration noise.
defaults:
  - override /model: null
  - override /adaptation: null
  - override /rollout: null
  - override /policy: ddpg
algorithm:
  name: ddpg
