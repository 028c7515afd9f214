# @package adaptation
# MMD model adaptation (paper eq. 10; AMPO's MMD variant): after each model round and rollout.
name: mmd
steps: 50                     # adaptation steps per model-training round
batch_size: 256               # real and simulated rows per step; AMPO
lr: 1.0e-4                    # Adam; AMPO
beta1: 0.5                    # AMPO
coeff: 1.0
bandwidths: [1.0e-3, 5.0e-3, 1.0e-2, 5.0e-2, 0.1, 1.0, 5.0, 10.0]  # RBF sigmas; AMPO
stop_epoch: null              # no adaptation from this epoch on (null = never stop)
feature: mean                 # CVAE only: latent means | samples
update: prior                 # CVAE only: prior | prior_and_encoder get the gradient
