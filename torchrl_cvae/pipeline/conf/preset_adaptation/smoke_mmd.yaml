# @package _global_
# The smoke preset's model adaptation: a few steps.
adaptation:
  steps: 5
