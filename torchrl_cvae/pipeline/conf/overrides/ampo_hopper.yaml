# @package _global_
# AMPO's MMD config for Hopper (RockySJ/ampo, config/hopper_mmd.py).
adaptation:
  steps: 1000                 # n_adapt_per_epoch, per model-training round
  stop_epoch: 45              # epoch_stop_adapt
