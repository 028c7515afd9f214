# @package sac
# SAC (MBPO's settings, method.md §5); target entropy and G come from the task.
num_cells: [256, 256]
lr: 3.0e-4
gamma: 0.99
tau: 5.0e-3
batch_size: 256
real_ratio: 0.05              # exact share of real transitions in each SAC batch
alpha_init: 1.0
utd_ratio: ${task.utd_ratio}  # G: SAC updates per env step
target_entropy: ${task.target_entropy}
