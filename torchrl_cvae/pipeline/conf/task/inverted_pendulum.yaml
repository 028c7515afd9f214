# @package task
# InvertedPendulum-v5. Loop values: MBPO's published config (jannerm/mbpo,
# examples/config/inverted_pendulum/0.py); facts (env id, sizes, termination):
# torchrl_cvae.envs.tasks.TASKS.
name: inverted_pendulum
max_episode_steps: null  # null = Gymnasium's registered length; preset=paper sets 150
target_entropy: -0.05  # MBPO
utd_ratio: 10  # SAC updates per env step (G); MBPO n_train_repeat
model_free_utd_ratio: 1  # G of the model-free baselines (SAC, DDPG)
init_random_frames: 500  # uniform-random env steps before learning; MBPO
epoch_length: 250  # env steps per epoch; MBPO
model_train_freq: 250  # env steps between model-training rounds; MBPO
rollout_schedule: [1, 15, 1, 1]  # [epoch_start, epoch_end, length_start, length_end]; MBPO (k = 1)
