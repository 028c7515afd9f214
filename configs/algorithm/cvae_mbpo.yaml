# @package algorithm
# The paper's method: CVAE world model with MMD model adaptation (§4 step 5).
name: cvae_mbpo
mmd_adaptation: true
