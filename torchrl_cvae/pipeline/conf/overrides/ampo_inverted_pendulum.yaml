# @package _global_
# AMPO for InvertedPendulum (RockySJ/ampo, config/invertedpendulum.py; AMPO publishes this task
# only for its Wasserstein variant, whose adaptation budget is used here).
adaptation:
  steps: 6                    # n_adapt_per_epoch
  stop_epoch: 6               # epoch_stop_adapt
  batch_size: 64              # adapt_batch_size
