# @package _global_
# AMPO, MMD variant (Shen et al. 2020): MBPO plus MMD between the ensemble's last-hidden-layer
# features of real and of simulated (s, a). Per-task adaptation budgets: conf/overrides/ampo_*.
defaults:
  - override /model: ensemble
  - override /adaptation: mmd
  - override /policy: sac
algorithm:
  name: ampo
