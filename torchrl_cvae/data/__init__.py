"""Data plumbing of model-based RL: exact real/model batch mixing, branched rollouts, schedules."""

from torchrl_cvae.data.branched_rollout import branched_rollout, drop_nonfinite
from torchrl_cvae.data.mixed_batch import TRANSITION_KEYS, sample_mixed, split_batch_size
from torchrl_cvae.data.rollout_schedule import rollout_length

__all__ = [
    "TRANSITION_KEYS",
    "branched_rollout",
    "drop_nonfinite",
    "rollout_length",
    "sample_mixed",
    "split_batch_size",
]
