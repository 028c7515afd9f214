# @package _global_
# A run of well under a minute on 2 CPU cores: tiny networks, budgets and buffers. The values of
# the parts an algorithm may not have are in conf/preset_{model,adaptation,rollout}/smoke_*.yaml.
task:
  max_episode_steps: 50
  init_random_frames: 100
  epoch_length: 100
  model_train_freq: 100
  utd_ratio: 1
total_frames: 400
frames_per_batch: 10
eval_every: 100
eval_episodes: 2
checkpoint_every_epochs: 1
progress: false
compile: false              # compiling (about 10 s) costs more than it saves in a run this short
policy:
  num_cells: [32, 32]
  batch_size: 32
