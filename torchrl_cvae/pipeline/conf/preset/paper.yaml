# @package _global_
# The paper's setting: "a maximum horizon of 150" for every task. Time-outs are truncation
# (Gymnasium's TimeLimit sets `truncated`, never `terminated`), so SAC bootstraps through them.
task:
  max_episode_steps: 150  # torchrl_cvae.envs.tasks.PAPER_MAX_EPISODE_STEPS
