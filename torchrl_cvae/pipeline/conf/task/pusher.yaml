# @package task
# Pusher-v5 (Gymnasium), not PETS's pusher: see the README's task section for the
# differences and why (the PETS model's object density is broken on MuJoCo >= 3).
# Loop values: mbrl-lib's published MBPO override for PETS's pusher (conf/overrides/mbpo_pusher.yaml).
name: pusher
max_episode_steps: null  # null = Gymnasium's registered length; preset=paper sets 150
target_entropy: -0.05  # mbrl-lib mbpo_pusher
utd_ratio: 20  # SAC updates per env step (G); mbrl-lib mbpo_pusher
model_free_utd_ratio: 1  # G of the model-free baselines (SAC, DDPG)
init_random_frames: 5000  # uniform-random env steps before learning; MBPO / mbrl-lib default
epoch_length: 150  # env steps per epoch; mbrl-lib mbpo_pusher (one 150-step trial)
model_train_freq: 250  # env steps between model-training rounds; MBPO / mbrl-lib default
rollout_schedule: [1, 15, 1, 1]  # [epoch_start, epoch_end, length_start, length_end]; mbrl-lib (k = 1)
