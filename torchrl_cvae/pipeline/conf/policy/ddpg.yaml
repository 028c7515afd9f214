# @package policy
# DDPG (Lillicrap et al. 2016) with the settings of CleanRL's and the TD3 paper's DDPG baseline.
name: ddpg
num_cells: [256, 256]
lr: 3.0e-4                    # actor and critic
gamma: 0.99
tau: 5.0e-3
batch_size: 256
noise_sigma: 0.1              # Gaussian exploration noise, in units of the action range's half-width
