# @package _global_
# Gymnasium's own episode lengths (InvertedPendulum, Swimmer, Hopper 1000; Pusher 100;
# Reacher 50; Reacher3D 150): torchrl_cvae.envs.tasks.TASKS.
task:
  max_episode_steps: null
