# @package gate
# M2AC's per-sample rollout gate (Pan et al., NeurIPS 2020), beyond the paper: at step h of k,
# keep the (k - h) / (2 (k + 1)) most certain branches (half when k = 1); the others stop.
name: m2ac
signal: null                  # null: latent_gjs (CVAE), gjs (ensemble); or any signal of the model
draws: 8                      # K latent draws per step of the CVAE's signals
