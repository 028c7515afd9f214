"""Tensordict keys shared by the world models (:class:`~torchrl_cvae.modules.CVAE`,
:class:`~torchrl_cvae.modules.GaussianEnsemble`) and the env that steps them
(:class:`~torchrl_cvae.envs.LearnedModelEnv`).

Every world model's ``step_module`` reads ``observation`` and ``action`` and writes its predictions
under the ``"prediction"`` namespace, so they never overwrite ground truth:

=================================  =================================================
key                                meaning
=================================  =================================================
``("prediction", "observation")``  s_{t+1} = s_t + Δs, real units
``("prediction", "reward")``       r_{t+1}, real units
``("prediction", "target")``       the standardised (Δs, r) the model drew (or its mean)
``("prediction", "member")``       ensemble only: the member that made the prediction
=================================  =================================================
"""

from __future__ import annotations

PREDICTED_OBSERVATION = ("prediction", "observation")
PREDICTED_REWARD = ("prediction", "reward")
PREDICTED_TARGET = ("prediction", "target")
PREDICTED_MEMBER = ("prediction", "member")

__all__ = ["PREDICTED_MEMBER", "PREDICTED_OBSERVATION", "PREDICTED_REWARD", "PREDICTED_TARGET"]
