"""What other parts need of a world model, as small protocols the world models implement.

Model adaptation (:class:`~torchrl_cvae.objectives.MMDLoss`,
:class:`~torchrl_cvae.trainers.MMDAdapter`) and the uncertainty signals of rollout gates and of
calibration (:func:`~torchrl_cvae.evaluation.uncertainty_signal`) ask the world model, never its
class: a new world model implements these methods and works with both, with no ``isinstance``
anywhere.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import torch
from tensordict import TensorDictBase
from torch import nn


@runtime_checkable
class AdaptableWorldModel(Protocol):
    """A world model whose features of real and simulated data MMD adaptation can align.

    Example:
        >>> from torchrl_cvae.modules import CVAE, GaussianEnsemble
        >>> cvae = CVAE(3, 1, encoder_cells=(8,), prior_cells=(8,), decoder_cells=(8,))
        >>> isinstance(cvae, AdaptableWorldModel), cvae.mmd_root
        (True, False)
        >>> ensemble = GaussianEnsemble(3, 1, num_members=2, num_elites=2, num_cells=(8,),
        ...                             weight_decays=(0.0, 0.0))
        >>> isinstance(ensemble, AdaptableWorldModel), ensemble.mmd_root
        (True, True)
    """

    #: ``False``: the loss is the sum over feature groups of MMD² (the paper's eq. 10, one
    #: group); ``True``: ``sqrt(max(Σ_groups MMD², 1e-6))`` (AMPO's, one group per member).
    mmd_root: bool

    def adaptation_features(
        self, real: TensorDictBase, simulated: TensorDictBase, *, feature: str, update: str
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Features ``[*groups, N, H]`` of real transitions and of simulated ``(s, a)``, both
        under the model's own keys; ``feature`` and ``update`` are the model's options."""
        ...

    def adaptation_parameters(self, update: str) -> list[nn.Parameter]:
        """The parameters adaptation moves."""
        ...


@runtime_checkable
class UncertaintyModel(Protocol):
    """A world model that scores its own transitions with named uncertainty signals.

    Example:
        >>> from torchrl_cvae.modules import CVAE
        >>> cvae = CVAE(3, 1, encoder_cells=(8,), prior_cells=(8,), decoder_cells=(8,))
        >>> isinstance(cvae, UncertaintyModel), cvae.default_gate_signal
        (True, 'decoder_variance')
        >>> cvae.uncertainty(torch.randn(4, 3), torch.randn(4, 1), num_draws=2)["encoder_kl"].shape
        torch.Size([4])
    """

    #: The names of the signals :meth:`uncertainty` computes.
    uncertainty_signals: tuple[str, ...]
    #: The signal a rollout gate uses when none is named.
    default_gate_signal: str

    def uncertainty(
        self,
        observation: torch.Tensor,
        action: torch.Tensor,
        *,
        num_draws: int = 8,
        signals: Sequence[str] | None = None,
    ) -> TensorDictBase:
        """``[N]`` signals (and ``("predictive", "loc"/"scale")`` when all are asked for)."""
        ...


@runtime_checkable
class SeedableWorldModel(Protocol):
    """A world model whose every draw comes from a generator it is given.

    :meth:`~torchrl_cvae.envs.LearnedModelEnv.set_seed` creates the generator and sets it here.

    Example:
        >>> from torchrl_cvae.modules import CVAE
        >>> cvae = CVAE(3, 1, encoder_cells=(8,), prior_cells=(8,), decoder_cells=(8,))
        >>> isinstance(cvae, SeedableWorldModel), cvae.generator is None
        (True, True)
    """

    #: ``None``: torch's global generator.
    generator: torch.Generator | None
