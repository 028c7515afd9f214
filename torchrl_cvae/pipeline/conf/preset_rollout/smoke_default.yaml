# @package _global_
# The smoke preset's rollouts: a small batch of start states.
rollout:
  batch_size: 200
