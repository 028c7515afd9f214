"""The loss a world-model trainer minimises: the sum of a loss module's ``loss_*`` outputs."""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDictBase
from torch import nn

from torchrl_cvae.trainers.compiled_call import CompiledCall

__all__ = ["TotalLoss"]


class TotalLoss:
    """Sum of the ``loss_*`` entries a loss module returns for a batch, optionally compiled.

    The world-model trainers (:class:`~torchrl_cvae.trainers.CVAEModelTrainer`, one per phase,
    and :class:`~torchrl_cvae.trainers.EnsembleModelTrainer`) take their gradient steps on this.

    Args:
        loss_module: a loss such as :class:`~torchrl_cvae.objectives.ELBOLoss`.

    Keyword Args:
        compile: ``False``, ``True`` or :func:`torch.compile` kwargs, as in
            :class:`~torchrl_cvae.trainers.CompiledCall` (inductor compiles the forward and,
            through AOTAutograd, its backward; a compiler failure warns once and runs eagerly).
            Only batches of the first batch's shape run compiled: the last, shorter batch of an
            epoch runs eagerly, because a second shape would make :func:`torch.compile` build a
            second graph, with dynamic shapes, for one batch an epoch.
        what: the loss, as the fallback warning names it. Default: ``"the model loss"``.

    Why compile: a CVAE step at batch 256 is bound by per-operator overhead, not by arithmetic,
    and inductor's fused kernels remove most of it (``benchmarks/world_model_efficiency.py``,
    the README's efficiency table). Compiling takes tens of seconds per loss and process, so it
    pays off in runs with many model epochs.

    Examples:
        >>> from tensordict import TensorDict
        >>> from torchrl_cvae.modules import CVAE
        >>> from torchrl_cvae.objectives import ELBOLoss
        >>> cvae = CVAE(3, 1, encoder_cells=(16,), prior_cells=(16,), decoder_cells=(16,))
        >>> total = TotalLoss(ELBOLoss(cvae))
        >>> td = TensorDict(observation=torch.randn(8, 3), action=torch.randn(8, 1),
        ...                 next=TensorDict(observation=torch.randn(8, 3), reward=torch.randn(8, 1),
        ...                                 batch_size=[8]), batch_size=[8])
        >>> total(td).shape
        torch.Size([])
    """

    def __init__(
        self,
        loss_module: nn.Module,
        *,
        compile: bool | dict[str, Any] = False,
        what: str = "the model loss",
    ) -> None:
        self.loss_module = loss_module
        self._compiled = CompiledCall(
            self._total, compile=compile, what=what, fallback="that loss runs eagerly"
        )
        self._shape: torch.Size | None = None  # the batch shape that runs compiled

    @property
    def compiled(self) -> bool:
        """Whether full batches run compiled (``False`` without ``compile`` or after a fallback)."""
        return self._compiled.compiled

    def _total(self, batch: TensorDictBase) -> torch.Tensor:
        out = self.loss_module(batch)
        return sum(v for k, v in out.items() if k.startswith("loss_"))

    def __call__(self, batch: TensorDictBase) -> torch.Tensor:
        if self._shape is None:
            self._shape = batch.shape
        if batch.shape == self._shape:
            return self._compiled(batch)
        return self._total(batch)
