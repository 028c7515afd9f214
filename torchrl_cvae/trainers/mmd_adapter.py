"""MMD model adaptation after each model round: the paper's eq. 10 for the CVAE, AMPO's for the ensemble."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import torch
from tensordict import TensorDict, TensorDictBase

from torchrl_cvae.modules.cvae import CVAE  # noqa: F401 (the doctest builds one)
from torchrl_cvae.modules.protocols import AdaptableWorldModel
from torchrl_cvae.objectives.functional import DEFAULT_MMD_BANDWIDTHS
from torchrl_cvae.objectives.mmd import MMDLoss
from torchrl_cvae.trainers._checks import check_transitions


class MMDAdapter:
    """Adam steps on :class:`~torchrl_cvae.objectives.MMDLoss` between real and simulated data.

    Each of the ``steps`` of :meth:`adapt` draws ``batch_size`` real transitions and
    ``batch_size`` simulated (s, a) pairs (with replacement) and takes one Adam step on the MMD.
    What moves: for a :class:`~torchrl_cvae.modules.CVAE`, the prior (the environment model's
    features of simulated data; ``update="prior_and_encoder"`` moves the encoder too); for a
    :class:`~torchrl_cvae.modules.GaussianEnsemble`, every member's hidden layers (AMPO's feature
    extractor), never the output heads. The optimiser state persists between rounds.

    Reference: Shen et al., "Model-based Policy Optimization with Unsupervised Model Adaptation",
    NeurIPS 2020 (arXiv:2010.09546): the MMD variant, its bandwidths and Adam(1e-4, β1 = 0.5).

    Args:
        world_model: the CVAE or the ensemble.

    Keyword Args:
        lr / betas: Adam. Default: ``1e-4`` / ``(0.5, 0.999)`` (AMPO).
        batch_size: real and simulated rows per step. Default: ``256`` (AMPO).
        coeff, bandwidths, feature, update: passed to :class:`~torchrl_cvae.objectives.MMDLoss`.

    Examples:
        >>> from tensordict import TensorDict
        >>> cvae = CVAE(3, 1, encoder_cells=(16,), prior_cells=(16,), decoder_cells=(16,))
        >>> real = TensorDict(observation=torch.randn(50, 3), action=torch.randn(50, 1),
        ...                   next=TensorDict(observation=torch.randn(50, 3),
        ...                                   reward=torch.randn(50, 1), batch_size=[50]),
        ...                   batch_size=[50])
        >>> simulated = real.select("observation", "action")
        >>> metrics = MMDAdapter(cvae, batch_size=16).adapt(real, simulated, steps=3)
        >>> sorted(metrics)
        ['adapt_steps', 'mmd_first', 'mmd_last']
    """

    metric_keys: tuple[str, ...] = ("mmd_first", "mmd_last", "adapt_steps")

    def __init__(
        self,
        world_model: AdaptableWorldModel,
        *,
        lr: float = 1e-4,
        betas: tuple[float, float] = (0.5, 0.999),
        batch_size: int = 256,
        coeff: float = 1.0,
        bandwidths: Sequence[float] = DEFAULT_MMD_BANDWIDTHS,
        feature: Literal["mean", "sample"] = "mean",
        update: Literal["prior", "prior_and_encoder"] = "prior",
    ) -> None:
        if batch_size < 2:  # the unbiased MMD needs two rows on each side
            raise ValueError(f"batch_size must be >= 2, got {batch_size}.")
        self.world_model, self.batch_size = world_model, batch_size
        self.loss = MMDLoss(
            world_model, bandwidths=bandwidths, coeff=coeff, feature=feature, update=update
        )
        adapted = world_model.adaptation_parameters(update)
        self.optimizer = torch.optim.Adam(adapted, lr=lr, betas=betas, fused=True)

    def adapt(self, real: TensorDictBase, model: TensorDictBase, *, steps: int) -> dict[str, float]:
        """``steps`` Adam steps; ``real`` holds full transitions, ``model`` simulated (s, a).

        Both are checked (keys, dtype, shapes, at least one row) before anything changes.
        """
        if steps < 0:
            raise ValueError(f"steps must be >= 0, got {steps}.")
        where = f"{type(self).__name__}.adapt"
        real = check_transitions(real, self.world_model, f"{where}, argument 'real'")
        model = check_transitions(
            model, self.world_model, f"{where}, argument 'model'", with_targets=False
        )
        values = []
        for _ in range(steps):
            batch = TensorDict(
                real=_sample(real, self.batch_size), model=_sample(model, self.batch_size)
            )
            out = self.loss(batch)
            self.optimizer.zero_grad(set_to_none=True)
            out["loss_mmd"].backward()
            self.optimizer.step()
            values.append(out["mmd"].item())
        return dict(
            mmd_first=values[0] if values else float("nan"),
            mmd_last=values[-1] if values else float("nan"),
            adapt_steps=float(steps),
        )

    def state_dict(self) -> dict[str, Any]:
        """The optimiser state (the weights are the world model's)."""
        return dict(optimizer=self.optimizer.state_dict())

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.optimizer.load_state_dict(state["optimizer"])


def _sample(data: TensorDictBase, n: int) -> TensorDictBase:
    return data[torch.randint(data.shape[0], (n,), device=data.device)]
