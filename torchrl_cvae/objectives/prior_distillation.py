"""Prior distillation loss (paper eq. 8)."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import dispatch

from torchrl_cvae.modules.cvae import CVAE, POSTERIOR_LOC, POSTERIOR_SCALE, PRIOR_LOC, PRIOR_SCALE
from torchrl_cvae.objectives._cvae_loss import CVAELossBase
from torchrl_cvae.objectives.functional import gaussian_kl


class PriorDistillationLoss(CVAELossBase):
    """Distils the prior from the encoder: KL(sg[q_θ(z|s,a,Δs,r)] ‖ p_θ̂(z|s,a)) (eq. 8).

    The encoder runs under ``torch.no_grad()``: its distribution is the fixed target (the teacher),
    and only the prior's parameters receive gradient. Run after ELBO training in each model-training
    round ("knowledge distillation", paper §4.2); its value is the paper's Fig. 11(b) curve.

    Args:
        cvae: the :class:`~torchrl_cvae.modules.CVAE`.

    Keyword Args:
        coeff: weight of the term, schedulable. Default: ``1.0``.
        reduction: ``"mean"``, ``"sum"`` or ``"none"``. Default: ``"mean"``.

    Output keys: ``loss_prior_kl`` and the detached diagnostic ``prior_kl``.

    Examples:
        >>> from tensordict import TensorDict
        >>> cvae = CVAE(3, 1, encoder_cells=(16,), prior_cells=(16,), decoder_cells=(16,))
        >>> td = TensorDict(observation=torch.randn(8, 3), action=torch.randn(8, 1),
        ...                 next=TensorDict(observation=torch.randn(8, 3), reward=torch.randn(8, 1),
        ...                                 batch_size=[8]), batch_size=[8])
        >>> PriorDistillationLoss(cvae)(td)["loss_prior_kl"].shape
        torch.Size([])
    """

    _schedulable_buffers = frozenset({"coeff"})

    def __init__(self, cvae: CVAE, *, coeff: float = 1.0, reduction: str = "mean") -> None:
        super().__init__(cvae, reduction=reduction)
        self.register_coeff_buffer("coeff", coeff)

    @property
    def out_keys(self) -> list[str]:
        return ["loss_prior_kl", "prior_kl"]

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        cvae = self.cvae
        td = cvae.condition(self._inputs(tensordict))
        with torch.no_grad():
            td = cvae.encoder(cvae.target(td))
        td = cvae.prior(td)
        kl = gaussian_kl(
            td.get(POSTERIOR_LOC), td.get(POSTERIOR_SCALE), td.get(PRIOR_LOC), td.get(PRIOR_SCALE)
        )
        out = TensorDict(
            loss_prior_kl=self.coeff * self._reduce(kl, tensordict), prior_kl=kl.detach().mean()
        )
        self._clear_weakrefs(tensordict, out)
        return out
