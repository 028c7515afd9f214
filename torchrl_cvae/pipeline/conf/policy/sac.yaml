# @package policy
# SAC (MBPO's settings); the target entropy and G come from the task.
name: sac
num_cells: [256, 256]
lr: 3.0e-4
gamma: 0.99
tau: 5.0e-3
batch_size: 256
alpha_init: 1.0
