# @package algorithm
# Ablation: the CVAE method without MMD adaptation (method.md §7, CVAE_no_adapt).
name: cvae_no_adapt
mmd_adaptation: false
