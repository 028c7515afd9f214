task:
  name: hopper
  max_episode_steps: 150
  target_entropy: -1.0
  utd_ratio: 20
  model_free_utd_ratio: 1
  init_random_frames: 5000
  epoch_length: 1000
  model_train_freq: 250
  rollout_schedule:
  - 20
  - 150
  - 1
  - 15
algorithm:
  name: mbpo
policy:
  name: sac
  num_cells:
  - 256
  - 256
  lr: 0.0003
  gamma: 0.99
  tau: 0.005
  batch_size: 256
  alpha_init: 1.0
model:
  name: ensemble
  normalize_targets: true
  lr: 0.001
  batch_size: 256
  holdout_ratio: 0.2
  max_holdout: 5000
  max_epochs: 100
  patience: 5
  min_improvement: 0.01
  bound_coeff: 0.01
  compile: false
  num_members: 7
  num_elites: 5
  num_cells:
  - 200
  - 200
  - 200
  - 200
  weight_decays:
  - 2.5e-05
  - 5.0e-05
  - 7.5e-05
  - 7.5e-05
  - 0.0001
  rollout_mode: sampled
  bootstrap: true
adaptation: null
rollout:
  batch_size: 100000
  retain_epochs: 1
  real_ratio: 0.05
gate: null
logger:
  backend: csv
  project: torchrl_cvae
  mode: offline
seed: 2
seeds: null
stack_updates: true
device: cpu
total_frames: 30000
frames_per_batch: 10
num_collectors: 1
eval_every: 250
eval_episodes: 5
checkpoint_every_epochs: 1
keep_checkpoints_at: []
resume: auto
run_dir: results/paper150_hopper_bf16/runs/mbpo/seed2
variant: null
max_consecutive_nonfinite: 100
max_nonfinite_env_steps: 100
progress: false
compile: true
precision: bf16
threads: 1
