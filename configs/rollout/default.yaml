# @package rollout
# Branched model rollouts (method.md §5): from rollout_batch_size real start states, k steps.
batch_size: 100000            # MBPO's rollout_batch_size
schedule: ${task.rollout_schedule}  # [epoch_a, epoch_b, k_a, k_b]; paper: k = 1
retain_epochs: 1              # the model buffer keeps this many epochs of rollouts
model_train_freq: ${task.model_train_freq}
epoch_length: ${task.epoch_length}
init_random_frames: ${task.init_random_frames}
