# @package gate
# MACURA's per-sample rollout gate (Frauenknecht et al., ICML 2024), beyond the paper: a branch
# stops once its uncertainty reaches κ, the running mean of ξ × the ζ-quantile of step-1
# uncertainty. task.rollout_schedule's k is then the longest a branch may run (MACURA: 10).
name: macura
signal: null                  # null: the model's default, evaluation.CVAE_GATE_SIGNAL or ENSEMBLE_GATE_SIGNAL
draws: 8                      # K latent draws per step of the CVAE's signals
xi: 1.0                       # ξ; MACURA uses 30 (ζ 90) on Hopper, 0.3 (ζ 95) on Walker
zeta: 95.0                    # ζ, a percentile
history: 2000                 # the first-step bars κ averages (MACURA)
