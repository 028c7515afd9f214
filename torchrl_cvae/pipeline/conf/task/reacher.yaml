# @package task
# Reacher-v5 (2-DoF planar reacher). Neither MBPO nor AMPO publish a config for it: loop
# values are MBPO's defaults for tasks other than InvertedPendulum (docs/method.md §5).
name: reacher
max_episode_steps: null  # null = Gymnasium's registered length; preset=paper sets 150
target_entropy: -2.0  # no published value; SAC's default heuristic -dim(A)
utd_ratio: 20  # SAC updates per env step (G); MBPO's value for tasks other than InvertedPendulum
model_free_utd_ratio: 1  # G of the model-free baselines (SAC, DDPG)
init_random_frames: 5000  # uniform-random env steps before learning; MBPO default
epoch_length: 1000  # env steps per epoch; MBPO default
model_train_freq: 250  # env steps between model-training rounds; MBPO default
rollout_schedule: [1, 15, 1, 1]  # [epoch_start, epoch_end, length_start, length_end]; k = 1 (paper)
