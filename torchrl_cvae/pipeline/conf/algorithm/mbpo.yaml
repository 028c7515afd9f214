# @package _global_
# MBPO (Janner et al. 2019): a probabilistic ensemble world model, SAC on mixed data.
defaults:
  - override /model: ensemble
  - override /adaptation: null
  - override /policy: sac
algorithm:
  name: mbpo
