# @package task
# Swimmer-v5 (Gymnasium's standard swimmer, not AMPO/MBBL's "fixed" swimmer). MBPO has no
# Swimmer config; loop values follow AMPO's published swimmer config (RockySJ/ampo).
# Note: with SAC's gamma = 0.99 returns stall near 40 per 1000 steps (SB3 zoo uses 0.999).
name: swimmer
max_episode_steps: null  # null = Gymnasium's registered length; preset=paper sets 150
target_entropy: -1.0  # AMPO swimmer config
utd_ratio: 20  # SAC updates per env step (G); AMPO swimmer config
model_free_utd_ratio: 1  # G of the model-free baselines (SAC, DDPG)
init_random_frames: 2000  # uniform-random env steps before learning; AMPO main.py for Swimmer
epoch_length: 1000  # env steps per epoch; AMPO
model_train_freq: 250  # env steps between model-training rounds; AMPO / MBPO
rollout_schedule: [1, 20, 1, 1]  # [epoch_start, epoch_end, length_start, length_end]; AMPO (k = 1)
