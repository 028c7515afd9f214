# @package task
# InvertedPendulum-v5. Loop values: MBPO's published config (jannerm/mbpo,
# examples/config/inverted_pendulum/0.py); facts: torchrl_cvae.envs.tasks.TASKS.
name: inverted_pendulum
env_id: InvertedPendulum-v5
observation_dim: 4
action_dim: 1
default_max_episode_steps: 1000  # Gymnasium registry value
max_episode_steps: ${.default_max_episode_steps}  # preset=paper sets 150
termination_fn: inverted_pendulum  # torchrl_cvae.envs.termination.get_termination_fn
target_entropy: -0.05  # MBPO
utd_ratio: 10  # SAC updates per env step (G); MBPO n_train_repeat
init_random_frames: 500  # uniform-random env steps before learning; MBPO
epoch_length: 250  # env steps per epoch; MBPO
model_train_freq: 250  # env steps between model-training rounds; MBPO
rollout_schedule: [1, 15, 1, 1]  # [epoch_start, epoch_end, length_start, length_end]; MBPO (k = 1)
