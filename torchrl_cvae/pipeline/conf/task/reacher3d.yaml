# @package task
# Reacher3D: PETS's 7-DoF reacher, written in this project (torchrl_cvae.envs.reacher3d) and
# registered on `import torchrl_cvae`. No MBPO config exists; loop values follow mbrl-lib's
# MBPO override for the other PETS arm task (mbpo_pusher), which shares the 7-DoF arm and
# the 150-step trials.
name: reacher3d
max_episode_steps: null  # null = Gymnasium's registered length; preset=paper sets 150
target_entropy: -0.05  # by analogy with mbrl-lib mbpo_pusher; no published value
utd_ratio: 20  # SAC updates per env step (G); mbrl-lib mbpo_pusher
model_free_utd_ratio: 1  # G of the model-free baselines (SAC, DDPG)
init_random_frames: 5000  # uniform-random env steps before learning; MBPO default
epoch_length: 150  # env steps per epoch; one PETS trial, as mbrl-lib mbpo_pusher
model_train_freq: 250  # env steps between model-training rounds; MBPO default
rollout_schedule: [1, 15, 1, 1]  # [epoch_start, epoch_end, length_start, length_end]; k = 1 (paper)
