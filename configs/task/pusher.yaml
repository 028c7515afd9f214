# @package task
# Pusher-v5 (Gymnasium), not PETS's pusher: see the README's task section for the
# differences and why (the PETS model's object density is broken on MuJoCo >= 3).
# Loop values: mbrl-lib's published MBPO override for PETS's pusher (conf/overrides/mbpo_pusher.yaml).
name: pusher
env_id: Pusher-v5
observation_dim: 23
action_dim: 7
default_max_episode_steps: 100  # Gymnasium registry value
max_episode_steps: ${.default_max_episode_steps}  # preset=paper sets 150
termination_fn: none  # Pusher never terminates
target_entropy: -0.05  # mbrl-lib mbpo_pusher
utd_ratio: 20  # SAC updates per env step (G); mbrl-lib mbpo_pusher
init_random_frames: 5000  # uniform-random env steps before learning; MBPO / mbrl-lib default
epoch_length: 150  # env steps per epoch; mbrl-lib mbpo_pusher (one 150-step trial)
model_train_freq: 250  # env steps between model-training rounds; MBPO / mbrl-lib default
rollout_schedule: [1, 15, 1, 1]  # [epoch_start, epoch_end, length_start, length_end]; mbrl-lib (k = 1)
