# @package rollout
# Branched model rollouts (docs/method.md): k steps from batch_size real start states, with k
# from task.rollout_schedule; the policy learns on batches with an exact real_ratio share of real data.
batch_size: 100000            # MBPO's rollout_batch_size
retain_epochs: 1              # the model buffer keeps this many epochs of rollouts
real_ratio: 0.05              # exact share of real transitions in each policy batch; MBPO
