# Runs of a multirun side by side on this machine, through Hydra's joblib launcher
# (hydra-joblib-launcher): `torchrl-cvae-train -m hydra/launcher=local ...`.
# Each run gets 1 torch thread (cvae_mbpo.yaml: threads), so n_jobs = the cores to use.
defaults:
  - joblib
n_jobs: 2
