"""The contracts between a training loop and the parts of a model-based (or model-free) algorithm.

A loop that trains a world model, adapts it and updates a policy needs only these methods, so any
world model, adaptation or policy learner that has them can take part: the CVAE and the ensemble
trainers (:class:`~torchrl_cvae.trainers.CVAEModelTrainer`,
:class:`~torchrl_cvae.trainers.EnsembleModelTrainer`), the MMD adapter
(:class:`~torchrl_cvae.trainers.MMDAdapter`), the SAC and DDPG updaters
(:class:`~torchrl_cvae.trainers.SACUpdater`, :class:`~torchrl_cvae.trainers.DDPGUpdater`).
Each part names the metrics it returns in ``metric_keys``, so a logger can fix its columns before
the first row and never drop a metric unseen.

Examples:
    >>> from torchrl_cvae.trainers.protocols import ModelTrainer
    >>> class ConstantModel:  # a do-nothing model trainer, for a loop that must not learn a model
    ...     metric_keys = ("rounds",)
    ...     def __init__(self): self.rounds = 0
    ...     def train(self, data): self.rounds += 1; return {"rounds": self.rounds}
    ...     def state_dict(self): return {"rounds": self.rounds}
    ...     def load_state_dict(self, state): self.rounds = state["rounds"]
    >>> isinstance(ConstantModel(), ModelTrainer)
    True
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from tensordict import TensorDictBase


@runtime_checkable
class Stateful(Protocol):
    """Saves and restores everything a resumed run needs (weights, optimisers, counters)."""

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


@runtime_checkable
class ModelTrainer(Stateful, Protocol):
    """One model-training round on all real transitions so far; returns its metrics."""

    metric_keys: tuple[str, ...]

    def train(self, data: TensorDictBase) -> dict[str, float]: ...


@runtime_checkable
class Adapter(Stateful, Protocol):
    """Adapts the world model on real transitions and simulated (s, a); returns its metrics."""

    metric_keys: tuple[str, ...]

    def adapt(
        self, real: TensorDictBase, model: TensorDictBase, *, steps: int
    ) -> dict[str, float]: ...


@runtime_checkable
class PolicyUpdater(Stateful, Protocol):
    """One gradient step of a policy learner; skips (and counts) non-finite steps.

    ``update`` returns a TensorDict of detached scalars: the ``metric_keys`` and ``skipped``.
    """

    metric_keys: tuple[str, ...]
    skipped_updates: int
    consecutive_skips: int

    def update(self, batch: TensorDictBase) -> TensorDictBase: ...
