"""The rollout phase of a model-based run: MBPO's branched rollout, or one gated per sample."""

from __future__ import annotations

import math
from typing import Any

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase

from torchrl_cvae.data.branched_rollout import branched_rollout
from torchrl_cvae.data.gated_rollout import RolloutGate, UncertaintyFn, gated_rollout

__all__ = ["ModelRollout"]


class ModelRollout:
    """Imagined transitions for the model buffer, from real start states, with their metrics.

    Without a gate, :func:`~torchrl_cvae.data.branched_rollout` (MBPO: every branch runs ``k``
    steps; terminated branches restart) and no metrics. With one,
    :func:`~torchrl_cvae.data.gated_rollout` (``k`` is then the longest a branch may run) and the
    metrics :attr:`metric_keys`: the share of the ``B × k`` possible transitions kept
    (``rollout_kept_share``), the mean kept length per start state (``rollout_mean_length``),
    the gate's threshold if it has one (``rollout_threshold``, MACURA's κ) and the share of start
    states still kept at each step ``h`` up to ``max_horizon`` (``rollout_kept_step<h>``, NaN past
    this rollout's ``k``).

    Args:
        gate: a :class:`~torchrl_cvae.data.gated_rollout.RolloutGate`, or ``None``.
        uncertainty_fn: the gate's signal, e.g.
            :func:`~torchrl_cvae.evaluation.uncertainty_signal`.

    Keyword Args:
        max_horizon: the longest ``k`` the run uses (its rollout schedule's). Default: ``1``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> from torchrl.data import Unbounded
        >>> from torchrl_cvae import CVAE, CVAEWorldModel
        >>> from torchrl_cvae.data import M2ACGate
        >>> env = CVAEWorldModel(CVAE(3, 1, encoder_cells=(8,), prior_cells=(8,),
        ...                           decoder_cells=(8,)), observation_spec=Unbounded(shape=(3,)),
        ...                      action_spec=Unbounded(shape=(1,)))
        >>> policy = TensorDictModule(lambda obs: obs[..., :1].tanh(), in_keys=["observation"],
        ...                           out_keys=["action"])
        >>> rollout = ModelRollout(M2ACGate(), lambda obs, action: obs[:, 0], max_horizon=2)
        >>> fake, metrics = rollout(env, policy, TensorDict(observation=torch.randn(20, 3),
        ...                                                 batch_size=[20]), 2)
        >>> metrics["rollout_kept_step1"], metrics["rollout_kept_step2"], fake.shape
        (0.35, 0.05, torch.Size([8]))
    """

    def __init__(
        self,
        gate: RolloutGate | None = None,
        uncertainty_fn: UncertaintyFn | None = None,
        *,
        max_horizon: int = 1,
    ) -> None:
        if (gate is None) != (uncertainty_fn is None):
            raise ValueError("a gate needs an uncertainty_fn, and an uncertainty_fn a gate.")
        if max_horizon < 1:
            raise ValueError(f"max_horizon must be >= 1, got {max_horizon}.")
        self.gate, self.uncertainty_fn, self.max_horizon = gate, uncertainty_fn, max_horizon

    @property
    def metric_keys(self) -> tuple[str, ...]:
        """The keys of the metrics :meth:`__call__` returns (none without a gate)."""
        if self.gate is None:
            return ()
        steps = tuple(f"rollout_kept_step{h}" for h in range(1, self.max_horizon + 1))
        return ("rollout_kept_share", "rollout_mean_length", "rollout_threshold", *steps)

    def __call__(
        self,
        model_env: EnvBase,
        policy: TensorDictModuleBase,
        start: TensorDictBase,
        horizon: int,
    ) -> tuple[TensorDictBase, dict[str, float]]:
        if self.gate is None:
            return branched_rollout(model_env, policy, start, horizon), {}
        if horizon > self.max_horizon:
            raise ValueError(f"horizon {horizon} exceeds max_horizon={self.max_horizon}.")
        fake, shares = gated_rollout(
            model_env, policy, start, horizon, self.gate, self.uncertainty_fn
        )
        num = start.shape[0]
        metrics = dict(
            rollout_kept_share=fake.shape[0] / (num * horizon),
            rollout_mean_length=fake.shape[0] / num,
            rollout_threshold=float(getattr(self.gate, "threshold", float("nan"))),
        )
        for h in range(1, self.max_horizon + 1):
            metrics[f"rollout_kept_step{h}"] = float(shares[h - 1]) if h <= horizon else math.nan
        return fake, metrics

    def state_dict(self) -> dict[str, Any]:
        """The gate's state (MACURA's history of bars); empty without a gate."""
        return {} if self.gate is None else dict(gate=self.gate.state_dict())

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if self.gate is not None:
            self.gate.load_state_dict(state["gate"])
