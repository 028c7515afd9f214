# @package _global_
# Ablation: the CVAE method without model adaptation (the paper's CVAE_no_adapt).
defaults:
  - override /model: cvae
  - override /adaptation: null
  - override /policy: sac
algorithm:
  name: cvae_no_adapt
