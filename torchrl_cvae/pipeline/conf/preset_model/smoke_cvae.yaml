# @package _global_
# The smoke preset's CVAE: tiny networks.
model:
  encoder_cells: [32, 32]
  prior_cells: [32, 32]
  decoder_cells: [32]
  max_epochs: 20
