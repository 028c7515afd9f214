# @package model
# MBPO's probabilistic ensemble world model (docs/method.md) and its model-training round.
name: ensemble
num_members: 7
num_elites: 5                 # chosen by hold-out MSE after each round
num_cells: [200, 200, 200, 200]
weight_decays: [2.5e-5, 5.0e-5, 7.5e-5, 7.5e-5, 1.0e-4]  # per layer (4 hidden + output); MBPO
normalize_targets: true
rollout_mode: sampled         # sampled: compute only each row's drawn elite | all: every member
lr: 1.0e-3
batch_size: 256
holdout_ratio: 0.2            # of all real data, at most max_holdout
max_holdout: 5000
max_epochs: 100               # per round, with early stopping
patience: 5                   # epochs without > min_improvement (relative) hold-out gain; MBPO
min_improvement: 0.01
bound_coeff: 0.01             # MBPO's log-variance bound penalty
compile: false                # torch.compile the training loss (README: little gain on CPU)
bootstrap: true               # each member trains on its own resample of the round's data
