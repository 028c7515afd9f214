# @package _global_
# Gymnasium's own episode lengths (InvertedPendulum, Swimmer, Hopper 1000; Pusher 100;
# Reacher 50; Reacher3D 150), i.e. the task files' defaults, stated explicitly.
task:
  max_episode_steps: ${task.default_max_episode_steps}
