task:
  name: inverted_pendulum
  env_id: InvertedPendulum-v5
  observation_dim: 4
  action_dim: 1
  default_max_episode_steps: 1000
  max_episode_steps: 150
  termination_fn: inverted_pendulum
  target_entropy: -0.05
  utd_ratio: 10
  init_random_frames: 500
  epoch_length: 250
  model_train_freq: 250
  rollout_schedule:
  - 1
  - 15
  - 1
  - 1
algorithm:
  name: cvae_mbpo
  mmd_adaptation: true
model:
  latent_dim: null
  encoder_cells:
  - 200
  - 200
  - 200
  prior_cells:
  - 200
  - 200
  - 200
  decoder_cells:
  - 200
  - 200
  normalize_targets: true
  lr: 0.001
  weight_decay: 0.0
  batch_size: 256
  holdout_ratio: 0.2
  max_holdout: 5000
  max_epochs: 100
  patience: 5
  min_improvement: 0.01
  early_stopping_metric: mse
  distill: true
  finetune_nll: true
  kl_coeff: 1.0
  num_samples: 1
  bound_coeff: 0.01
  mmd:
    steps: 50
    lr: 0.0001
    beta1: 0.5
    coeff: 1.0
    feature: mean
    update: prior
    bandwidths:
    - 0.001
    - 0.005
    - 0.01
    - 0.05
    - 0.1
    - 1.0
    - 5.0
    - 10.0
    stop_epoch: null
sac:
  num_cells:
  - 256
  - 256
  lr: 0.0003
  gamma: 0.99
  tau: 0.005
  batch_size: 256
  real_ratio: 0.05
  alpha_init: 1.0
  utd_ratio: 10
  target_entropy: -0.05
rollout:
  batch_size: 100000
  schedule:
  - 1
  - 15
  - 1
  - 1
  retain_epochs: 1
  model_train_freq: 250
  epoch_length: 250
  init_random_frames: 500
logger:
  backend: csv
  project: torchrl_cvae
  mode: offline
seed: 0
device: cpu
total_frames: 1500
frames_per_batch: 10
num_collectors: 1
eval_every: 250
eval_episodes: 5
checkpoint_every_epochs: 4
resume: false
run_dir: results/compile_check/runs/true
max_consecutive_nonfinite: 100
progress: false
compile: true
