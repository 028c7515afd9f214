"""MBPO's training loss of the probabilistic ensemble: Gaussian NLL, bound penalty, weight decay."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import dispatch
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule

from torchrl_cvae._utils import check_tensor
from torchrl_cvae.modules.ensemble import GaussianEnsemble
from torchrl_cvae.objectives.functional import gaussian_nll
from torchrl_cvae.objectives.transition_keys import TransitionKeys


class EnsembleNLLLoss(LossModule):
    """Loss of a :class:`~torchrl_cvae.modules.GaussianEnsemble`, as MBPO trains it.

    For member e with mean μ_e and log-variance ℓ_e of the standardised target x = [Δs, r]
    (dimension d), MBPO's per-row term is

    .. math::
        \\frac{1}{d}\\sum_{j=1}^{d} (μ_{e,j} - x_j)^2 e^{-ℓ_{e,j}} + ℓ_{e,j}
        \\;=\\; \\frac{2}{d}\\left(-\\log \\mathcal{N}(x; μ_e, e^{ℓ_e}) \\right) - \\log 2π,

    averaged over the member's rows and summed over members (``loss_nll``). ``loss_bounds`` is
    ``bound_coeff · (Σ max_log_var − Σ min_log_var)`` and ``loss_weight_decay`` the ensemble's
    per-layer L2 term (:meth:`~torchrl_cvae.modules.GaussianEnsemble.weight_decay_loss`). Keeping
    MBPO's scale (a mean over dimensions, not the summed NLL) keeps the relative weight of its two
    regularisers. Janner et al. 2019, arXiv:1906.08253; Chua et al. 2018, arXiv:1805.12114.

    Input layout: a tensordict of batch ``[E, B]`` gives member e the rows ``[e]`` (bootstrap
    resamples); any other batch (``[B]``, ...) is scored by every member.

    Args:
        ensemble: the :class:`~torchrl_cvae.modules.GaussianEnsemble`.

    Keyword Args:
        bound_coeff: weight of the log-variance bound penalty. Default: ``0.01`` (MBPO).
        weight_decay_coeff: multiplier of the ensemble's per-layer weight decays. Default: ``1.0``.
        coeff: weight of the NLL term. Default: ``1.0``.

    Output keys: ``loss_nll``, ``loss_bounds``, ``loss_weight_decay``; detached diagnostics ``nll``
    (the Gaussian NLL summed over target dims, mean over rows and members, the same quantity as the
    CVAE's env NLL), ``mse`` (squared error of the means, standardised units), and the per-member
    vectors ``nll_per_member`` and ``mse_per_member`` (shape ``[E]``).

    Examples:
        >>> from tensordict import TensorDict
        >>> ens = GaussianEnsemble(3, 1, num_members=2, num_elites=1, num_cells=(8,),
        ...                        weight_decays=(1e-4, 1e-4))
        >>> td = TensorDict(observation=torch.randn(2, 6, 3), action=torch.randn(2, 6, 1),
        ...                 next=TensorDict(observation=torch.randn(2, 6, 3),
        ...                                 reward=torch.randn(2, 6, 1), batch_size=[2, 6]),
        ...                 batch_size=[2, 6])
        >>> out = EnsembleNLLLoss(ens)(td)
        >>> sorted(k for k in out.keys() if k.startswith("loss_")), out["mse_per_member"].shape
        (['loss_bounds', 'loss_nll', 'loss_weight_decay'], torch.Size([2]))
    """

    _AcceptedKeys = TransitionKeys  # remappable with set_keys
    default_keys = TransitionKeys
    tensor_keys: TransitionKeys
    ensemble: GaussianEnsemble
    _schedulable_buffers = frozenset({"coeff", "bound_coeff", "weight_decay_coeff"})

    def __init__(
        self,
        ensemble: GaussianEnsemble,
        *,
        bound_coeff: float = 0.01,
        weight_decay_coeff: float = 1.0,
        coeff: float = 1.0,
    ) -> None:
        super().__init__()
        if not isinstance(ensemble, GaussianEnsemble):
            raise TypeError(
                f"EnsembleNLLLoss expects a GaussianEnsemble, got {type(ensemble).__name__}."
            )
        self.ensemble = ensemble
        self.register_coeff_buffer("coeff", coeff)
        self.register_coeff_buffer("bound_coeff", bound_coeff)
        self.register_coeff_buffer("weight_decay_coeff", weight_decay_coeff)

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass  # no value estimator

    @property
    def in_keys(self) -> list[NestedKey]:
        keys = self.tensor_keys
        return [keys.observation, keys.action, keys.next_observation, keys.reward]

    @property
    def out_keys(self) -> list[str]:
        return [
            "loss_nll",
            "loss_bounds",
            "loss_weight_decay",
            "nll",
            "mse",
            "nll_per_member",
            "mse_per_member",
        ]

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        ens, keys, where = self.ensemble, self.tensor_keys, type(self).__name__
        obs = check_tensor(tensordict, keys.observation, last_dim=ens.observation_dim, where=where)
        batch = obs.shape[:-1]
        action, next_obs, reward = (
            check_tensor(tensordict, key, last_dim=dim, where=where, batch_shape=batch)
            for key, dim in (
                (keys.action, ens.action_dim),
                (keys.next_observation, ens.observation_dim),
                (keys.reward, 1),
            )
        )
        condition = ens.condition(obs, action)
        target = ens.target(obs, next_obs, reward)
        if not (len(batch) >= 2 and batch[0] == ens.num_members):  # shared rows
            condition = condition.expand(ens.num_members, *condition.shape)
            target = target.expand(ens.num_members, *target.shape)
        loc, log_var = ens(condition)
        row_dims = tuple(range(1, loc.ndim - 1))
        sq_err = (loc - target).pow(2)
        mbpo_term = (sq_err * torch.exp(-log_var) + log_var).mean(-1)  # [E, *rows]
        nll = gaussian_nll(target, loc, torch.exp(0.5 * log_var)).detach()
        if row_dims:  # mean over each member's rows
            mbpo_term, nll = mbpo_term.mean(row_dims), nll.mean(row_dims)
        mse_per_member = sq_err.detach().mean((*row_dims, -1))
        out = TensorDict(
            loss_nll=self.coeff * mbpo_term.sum(),
            loss_bounds=self.bound_coeff * ens.bound_penalty(),
            loss_weight_decay=self.weight_decay_coeff * ens.weight_decay_loss(),
            nll=nll.mean(),
            mse=mse_per_member.mean(),
            nll_per_member=nll,
            mse_per_member=mse_per_member,
        )
        self._clear_weakrefs(tensordict, out)
        return out
