# @package task
# Hopper-v5. Loop values: MBPO's published config (jannerm/mbpo, examples/config/hopper/0.py);
# facts (env id, sizes, termination):
# torchrl_cvae.envs.tasks.TASKS.
name: hopper
max_episode_steps: null  # null = Gymnasium's registered length; preset=paper sets 150
target_entropy: -1.0  # MBPO
utd_ratio: 20  # SAC updates per env step (G); MBPO n_train_repeat (mbrl-lib uses 40)
model_free_utd_ratio: 1  # G of the model-free baselines (SAC, DDPG)
init_random_frames: 5000  # uniform-random env steps before learning; MBPO
epoch_length: 1000  # env steps per epoch; MBPO
model_train_freq: 250  # env steps between model-training rounds; MBPO
# [epoch_start, epoch_end, length_start, length_end]; MBPO ramps k from 1 to 15. The CVAE
# paper uses k = 1: override with task.rollout_schedule=[1,15,1,1].
rollout_schedule: [20, 150, 1, 15]
