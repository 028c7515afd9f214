# @package _global_
# The paper's method: CVAE world model, SAC on mixed real and model data, MMD model adaptation
# (docs/method.md, paper Algorithm 1 and eq. 10).
defaults:
  - override /model: cvae
  - override /adaptation: mmd
  - override /policy: sac
algorithm:
  name: cvae_mbpo
