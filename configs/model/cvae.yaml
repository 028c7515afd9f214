# @package model
# The CVAE world model (method.md §1-4) and its model-training round.
latent_dim: null              # null = dim(s) + dim(a) (paper §5.1)
encoder_cells: [200, 200, 200]
prior_cells: [200, 200, 200]
decoder_cells: [200, 200]
normalize_targets: true       # standardise (Δs, r) as well as (s, a)
lr: 1.0e-3
weight_decay: 0.0
batch_size: 256
holdout_ratio: 0.2            # of all real data, at most max_holdout
max_holdout: 5000
max_epochs: 100               # per phase and round, with early stopping
patience: 5                   # epochs without > min_improvement (relative) hold-out gain; MBPO
min_improvement: 0.01
early_stopping_metric: mse    # mse (MBPO) | loss
distill: true                 # eq. 8 after the ELBO
finetune_nll: true            # eq. 9 after distillation
kl_coeff: 1.0                 # β of eq. 7
num_samples: 1                # latent samples per transition (n of eqs. 7, 9)
bound_coeff: 0.01             # MBPO's log-variance bound penalty
mmd:                          # eq. 10 (used when algorithm.mmd_adaptation)
  steps: 50                   # adaptation steps per model-training round
  lr: 1.0e-4                  # AMPO
  beta1: 0.5                  # AMPO
  coeff: 1.0
  feature: mean               # mean | sample
  update: prior               # prior | prior_and_encoder
  bandwidths: [1.0e-3, 5.0e-3, 1.0e-2, 5.0e-2, 0.1, 1.0, 5.0, 10.0]  # AMPO
  stop_epoch: null            # no adaptation from this epoch on (null = never stop)
