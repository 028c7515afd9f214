"""Environment-model NLL loss (paper eq. 9)."""

from __future__ import annotations

from tensordict import TensorDict, TensorDictBase
from tensordict.nn import dispatch

from torchrl_cvae.modules.cvae import CVAE, PRIOR_LOC, PRIOR_SCALE
from torchrl_cvae.objectives._cvae_loss import CVAELossBase


class WorldModelNLLLoss(CVAELossBase):
    """NLL of the environment model, prior + decoder, on real transitions (eq. 9).

    .. math::
        \\mathcal{L} = -\\frac{1}{n}\\sum_{i=1}^{n} \\log q_φ(Δs, r | s, a, z_i),\\quad
        z_i \\sim p_{\\hat θ}(z|s,a)

    This is the model that imagines rollouts, trained end to end: z is a reparameterised sample of
    the prior, so gradients reach the prior and the decoder; the encoder is not used.

    Args:
        cvae: the :class:`~torchrl_cvae.modules.CVAE`.

    Keyword Args:
        num_samples: n, latent samples per transition. Default: ``1``.
        bound_coeff: weight of the decoder's log-variance bound penalty. Default: ``0.01``.
        coeff: weight of the NLL term, schedulable. Default: ``1.0``.
        reduction: ``"mean"``, ``"sum"`` or ``"none"``. Default: ``"mean"``.

    Output keys: ``loss_nll``, ``loss_bounds`` and the detached diagnostics ``nll`` and ``mse``
    (squared error of the decoder mean, standardised units).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> cvae = CVAE(3, 1, encoder_cells=(16,), prior_cells=(16,), decoder_cells=(16,))
        >>> td = TensorDict(observation=torch.randn(8, 3), action=torch.randn(8, 1),
        ...                 next=TensorDict(observation=torch.randn(8, 3), reward=torch.randn(8, 1),
        ...                                 batch_size=[8]), batch_size=[8])
        >>> sorted(WorldModelNLLLoss(cvae)(td).keys())
        ['loss_bounds', 'loss_nll', 'mse', 'nll']
    """

    _schedulable_buffers = frozenset({"coeff", "bound_coeff"})

    def __init__(
        self,
        cvae: CVAE,
        *,
        num_samples: int = 1,
        bound_coeff: float = 0.01,
        coeff: float = 1.0,
        reduction: str = "mean",
    ) -> None:
        super().__init__(cvae, reduction=reduction)
        self._init_decoder_terms(num_samples, bound_coeff)
        self.register_coeff_buffer("coeff", coeff)

    @property
    def out_keys(self) -> list[str]:
        return ["loss_nll", "loss_bounds", "nll", "mse"]

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        cvae = self.cvae
        td = cvae.prior(cvae.target(cvae.condition(self._inputs(tensordict))))
        nll, decoder_terms = self._decoder_nll(td, td.get(PRIOR_LOC), td.get(PRIOR_SCALE))
        out = TensorDict(
            loss_nll=self.coeff * self._reduce(nll, tensordict),
            **decoder_terms,
            nll=nll.detach().mean(),
        )
        self._clear_weakrefs(tensordict, out)
        return out
