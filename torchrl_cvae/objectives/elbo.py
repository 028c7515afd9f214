"""ELBO loss of the CVAE (paper eq. 7)."""

from __future__ import annotations

from tensordict import TensorDict, TensorDictBase
from tensordict.nn import dispatch

from torchrl_cvae.modules.cvae import (
    CVAE,
    POSTERIOR_LOC,
    POSTERIOR_SCALE,
    PRIOR_LOC,
    PRIOR_SCALE,
)
from torchrl_cvae.objectives._cvae_loss import CVAELossBase
from torchrl_cvae.objectives.functional import gaussian_kl


class ELBOLoss(CVAELossBase):
    """Negative evidence lower bound of the CVAE (eq. 7), trains encoder, prior and decoder jointly.

    .. math::
        \\mathcal{L} = \\beta\\, KL(q_θ(z|s,a,Δs,r) \\| p_{\\hat θ}(z|s,a))
        - \\frac{1}{n}\\sum_{i=1}^{n} \\log q_φ(Δs, r | s, a, z_i),\\quad z_i \\sim q_θ

    The KL is analytic. The z_i are drawn by hand with the reparameterisation trick
    (z = μ + σ·ε), because TorchRL's loss metaclass would make a probabilistic module return its
    mean inside a loss. The reconstruction term is computed in standardised target units.
    ``loss_bounds`` is MBPO's penalty keeping the decoder's learnable log-variance bounds tight.

    Args:
        cvae: the :class:`~torchrl_cvae.modules.CVAE`.

    Keyword Args:
        kl_coeff: β, schedulable (``loss.kl_coeff = 0.5``). Default: ``1.0``.
        num_samples: n, latent samples per transition. Default: ``1``.
        bound_coeff: weight of the log-variance bound penalty. Default: ``0.01``.
        reduction: ``"mean"``, ``"sum"`` or ``"none"``. Default: ``"mean"``.

    Output keys: ``loss_reconstruction``, ``loss_kl``, ``loss_bounds`` (summed by the caller) and the
    detached batch means ``kl``, ``nll``, ``elbo`` (= −(nll + kl)), ``mse`` (squared
    error of the decoder mean, standardised units), ``posterior_scale``, ``prior_scale``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> cvae = CVAE(3, 1, encoder_cells=(16,), prior_cells=(16,), decoder_cells=(16,))
        >>> loss = ELBOLoss(cvae)
        >>> td = TensorDict(observation=torch.randn(8, 3), action=torch.randn(8, 1),
        ...                 next=TensorDict(observation=torch.randn(8, 3), reward=torch.randn(8, 1),
        ...                                 batch_size=[8]), batch_size=[8])
        >>> out = loss(td)
        >>> sorted(k for k in out.keys() if k.startswith("loss_"))
        ['loss_bounds', 'loss_kl', 'loss_reconstruction']
    """

    _schedulable_buffers = frozenset({"kl_coeff", "bound_coeff"})

    def __init__(
        self,
        cvae: CVAE,
        *,
        kl_coeff: float = 1.0,
        num_samples: int = 1,
        bound_coeff: float = 0.01,
        reduction: str = "mean",
    ) -> None:
        super().__init__(cvae, reduction=reduction)
        self._init_decoder_terms(num_samples, bound_coeff)
        self.register_coeff_buffer("kl_coeff", kl_coeff)

    @property
    def out_keys(self) -> list[str]:
        return [
            "loss_reconstruction",
            "loss_kl",
            "loss_bounds",
            "kl",
            "nll",
            "elbo",
            "mse",
            "posterior_scale",
            "prior_scale",
        ]

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        cvae = self.cvae
        td = cvae.encoder(cvae.target(cvae.condition(self._inputs(tensordict))))
        td = cvae.prior(td)
        post_loc, post_scale = td.get(POSTERIOR_LOC), td.get(POSTERIOR_SCALE)
        kl = gaussian_kl(post_loc, post_scale, td.get(PRIOR_LOC), td.get(PRIOR_SCALE))

        nll, decoder_terms = self._decoder_nll(td, post_loc, post_scale)

        loss_reconstruction = self._reduce(nll, tensordict)
        loss_kl = self.kl_coeff * self._reduce(kl, tensordict)
        out = TensorDict(
            loss_reconstruction=loss_reconstruction,
            loss_kl=loss_kl,
            **decoder_terms,
            kl=kl.detach().mean(),
            nll=nll.detach().mean(),
            elbo=-(nll + kl).detach().mean(),
            posterior_scale=post_scale.detach().mean(),
            prior_scale=td.get(PRIOR_SCALE).detach().mean(),
        )
        self._clear_weakrefs(tensordict, out)
        return out
