# @package _global_
# AMPO for Swimmer (RockySJ/ampo, config/swimmer.py, Wasserstein variant's adaptation budget;
# note AMPO's Swimmer is MBBL's "fixed swimmer", not Gymnasium's Swimmer-v5).
adaptation:
  steps: 40                   # n_adapt_per_epoch
  stop_epoch: 6               # epoch_stop_adapt
