# @package _global_
# Model-free SAC (Haarnoja et al. 2018) through the same collector, buffer, evaluation and logs;
# task.model_free_utd_ratio updates per env step.
defaults:
  - override /model: null
  - override /adaptation: null
  - override /rollout: null
  - override /policy: sac
algorithm:
  name: sac
