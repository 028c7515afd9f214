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
  name: sac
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
model: null
adaptation: null
rollout: null
gate: null
logger:
  backend: csv
  project: torchrl_cvae
  mode: offline
seed: 3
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
run_dir: results/paper150_bf16/runs/hopper/sac/seed3
variant: null
max_consecutive_nonfinite: 100
max_nonfinite_env_steps: 100
progress: false
compile: true
precision: bf16
threads: 1
