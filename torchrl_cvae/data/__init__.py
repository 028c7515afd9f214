"""Data plumbing of model-based RL: exact real/model batch mixing, branched and gated rollouts,
schedules."""

from torchrl_cvae.data.branched_rollout import branched_rollout, drop_nonfinite
from torchrl_cvae.data.gated_rollout import RolloutGate, gated_rollout
from torchrl_cvae.data.m2ac_gate import M2ACGate
from torchrl_cvae.data.macura_gate import MACURAGate
from torchrl_cvae.data.mixed_batch import TRANSITION_KEYS, sample_mixed, split_batch_size
from torchrl_cvae.data.model_rollout import ModelRollout
from torchrl_cvae.data.rollout_schedule import rollout_length

__all__ = [
    "M2ACGate",
    "MACURAGate",
    "ModelRollout",
    "RolloutGate",
    "TRANSITION_KEYS",
    "branched_rollout",
    "drop_nonfinite",
    "gated_rollout",
    "rollout_length",
    "sample_mixed",
    "split_batch_size",
]
