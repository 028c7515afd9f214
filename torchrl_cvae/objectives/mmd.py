"""MMD model-adaptation loss: the paper's eq. 10 for the CVAE, AMPO's for the ensemble."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import dispatch
from tensordict.utils import NestedKey, unravel_key

from torchrl_cvae._utils import MissingKeyError
from torchrl_cvae.modules.protocols import AdaptableWorldModel
from torchrl_cvae.objectives._cvae_loss import CVAELossBase
from torchrl_cvae.objectives.functional import DEFAULT_MMD_BANDWIDTHS, mmd_rbf
from torchrl_cvae.objectives.transition_keys import TransitionKeys


class MMDLoss(CVAELossBase):
    """MMD² between features of real transitions and of simulated ones (model adaptation).

    The world model gives the features (:class:`~torchrl_cvae.modules.protocols.AdaptableWorldModel`).
    For a :class:`~torchrl_cvae.modules.CVAE` (the paper's eq. 10): real transitions (s, a, s', r)
    from the real buffer give encoder features z_e ~ q_θ(z|s,a,Δs,r); simulated (s, a) pairs from
    the model buffer give prior features z_m ~ p_θ̂(z|s,a). Minimising MMD²(z_e, z_m) pulls the
    environment model's features on its own rollouts towards the features of real data.

    For a :class:`~torchrl_cvae.modules.GaussianEnsemble` (AMPO, Shen et al. 2020,
    arXiv:2010.09546, its MMD variant): the features of both real and simulated (s, a) are each
    member's last hidden layer; the loss is AMPO's ``sqrt(max(Σ_members MMD², 1e-6))``, and its
    gradient reaches every hidden layer. (AMPO trains a copy of the layers for the simulated data
    and copies it back after the round; one set of layers trained on both is the same end state
    without the copy.) ``feature`` and ``update`` concern the CVAE only.

    The kernel is a sum of RBF kernels over ``bandwidths``; the unbiased estimator can be slightly
    negative. The input is a tensordict with two sub-tensordicts of any batch sizes: ``"real"``
    (full transitions) and ``"model"`` (``observation`` and ``action``), e.g.
    ``TensorDict(real=real_batch, model=model_batch)``.

    Args:
        world_model: an :class:`~torchrl_cvae.modules.protocols.AdaptableWorldModel`: the
            :class:`~torchrl_cvae.modules.CVAE` or the
            :class:`~torchrl_cvae.modules.GaussianEnsemble` (kept as ``self.world_model``).

    Keyword Args:
        bandwidths: RBF bandwidths σ. Default: AMPO's ``[1e-3, 5e-3, 1e-2, 5e-2, 0.1, 1, 5, 10]``.
        coeff: weight of the term, schedulable. Default: ``1.0``.
        feature: ``"mean"`` (latent means, the default) or ``"sample"`` (reparameterised samples).
        update: ``"prior"`` (encoder features detached, the default) or ``"prior_and_encoder"``.
        unbiased: use the unbiased estimator. Default: ``True``.

    Output keys: ``loss_mmd`` and the detached diagnostic ``mmd`` (for the ensemble, the square
    root above).

    Examples:
        >>> from tensordict import TensorDict
        >>> from torchrl_cvae.modules import CVAE, GaussianEnsemble
        >>> cvae = CVAE(3, 1, encoder_cells=(16,), prior_cells=(16,), decoder_cells=(16,))
        >>> real = TensorDict(observation=torch.randn(8, 3), action=torch.randn(8, 1),
        ...                   next=TensorDict(observation=torch.randn(8, 3),
        ...                                   reward=torch.randn(8, 1), batch_size=[8]),
        ...                   batch_size=[8])
        >>> model = TensorDict(observation=torch.randn(6, 3), action=torch.randn(6, 1), batch_size=[6])
        >>> MMDLoss(cvae)(TensorDict(real=real, model=model))["loss_mmd"].shape
        torch.Size([])
        >>> ensemble = GaussianEnsemble(3, 1, num_members=3, num_elites=2, num_cells=(16, 16),
        ...                             weight_decays=(0.0, 0.0, 0.0))
        >>> MMDLoss(ensemble)(TensorDict(real=real, model=model))["loss_mmd"].shape
        torch.Size([])
    """

    @dataclass
    class _AcceptedKeys(TransitionKeys):
        """Input keys, remappable with ``set_keys``.

        Attributes:
            real: sub-tensordict of real transitions. Default ``"real"``.
            model: sub-tensordict of simulated (s, a). Default ``"model"``.
            observation, action, next_observation, reward: keys inside those sub-tensordicts.
        """

        real: NestedKey = "real"
        model: NestedKey = "model"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    _schedulable_buffers = frozenset({"coeff"})
    _accepted_models = (AdaptableWorldModel,)
    _model_attribute = "world_model"
    world_model: AdaptableWorldModel

    def __init__(
        self,
        world_model: AdaptableWorldModel,
        *,
        bandwidths: Sequence[float] = DEFAULT_MMD_BANDWIDTHS,
        coeff: float = 1.0,
        feature: Literal["mean", "sample"] = "mean",
        update: Literal["prior", "prior_and_encoder"] = "prior",
        unbiased: bool = True,
    ) -> None:
        super().__init__(world_model)
        if feature not in ("mean", "sample"):
            raise ValueError(f"feature must be 'mean' or 'sample', got {feature!r}.")
        if update not in ("prior", "prior_and_encoder"):
            raise ValueError(f"update must be 'prior' or 'prior_and_encoder', got {update!r}.")
        bandwidths = torch.as_tensor(list(bandwidths), dtype=torch.float32)
        if bandwidths.numel() == 0 or (bandwidths <= 0).any():
            raise ValueError(
                f"bandwidths must be a non-empty list of positive numbers, got {bandwidths}."
            )
        self.register_buffer("bandwidths", bandwidths)
        self.register_coeff_buffer("coeff", coeff)
        self.feature, self.update, self.unbiased = feature, update, unbiased

    @property
    def in_keys(self) -> list[NestedKey]:
        keys = self.tensor_keys
        return [
            *(unravel_key((keys.real, k)) for k in super().in_keys),
            unravel_key((keys.model, keys.observation)),
            unravel_key((keys.model, keys.action)),
        ]

    @property
    def out_keys(self) -> list[str]:
        return ["loss_mmd", "mmd"]

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.tensor_keys
        for key in (keys.real, keys.model):
            if key not in tensordict.keys(include_nested=True):
                raise MissingKeyError(
                    f"MMDLoss: missing sub-tensordict {key!r} (expected 'real' and 'model')."
                )
        real = self._inputs(tensordict.get(keys.real))
        simulated = self._inputs(tensordict.get(keys.model), with_targets=False)
        h_real, h_model = self.world_model.adaptation_features(
            real, simulated, feature=self.feature, update=self.update
        )
        mmd = mmd_rbf(h_real, h_model, self.bandwidths, unbiased=self.unbiased).sum()
        if self.world_model.mmd_root:
            mmd = mmd.clamp_min(1e-6).sqrt()
        out = TensorDict(loss_mmd=self.coeff * mmd, mmd=mmd.detach())
        self._clear_weakrefs(tensordict, out)
        return out
