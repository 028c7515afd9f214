# @package gate
# M2AC's per-sample rollout gate (Pan et al., NeurIPS 2020), beyond the paper: at step h of k,
# keep the (k - h) / (2 (k + 1)) most certain branches (half when k = 1); the others stop.
name: m2ac
signal: null                  # null: the model's default, evaluation.CVAE_GATE_SIGNAL or ENSEMBLE_GATE_SIGNAL
draws: 8                      # K latent draws per step of the CVAE's signals
