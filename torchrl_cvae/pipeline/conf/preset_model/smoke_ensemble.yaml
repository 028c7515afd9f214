# @package _global_
# The smoke preset's ensemble: tiny networks.
model:
  num_members: 3
  num_elites: 2
  num_cells: [32, 32]
  weight_decays: [2.5e-5, 5.0e-5, 1.0e-4]
  max_epochs: 20
