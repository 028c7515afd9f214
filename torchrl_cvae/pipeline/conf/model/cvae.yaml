# @package model
# The CVAE world model (docs/method.md) and its model-training round.
name: cvae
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
compile: false                # torch.compile the training losses; pays off with many epochs
