"""Shared plumbing of the CVAE losses: input validation and reduction (keys: TransitionKeys)."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule

from torchrl_cvae._utils import check_tensor
from torchrl_cvae.modules.cvae import CONDITION_KEY, CVAE, TARGET_KEY
from torchrl_cvae.objectives.functional import gaussian_nll
from torchrl_cvae.objectives.transition_keys import TransitionKeys


class CVAELossBase(LossModule):
    """Base of the CVAE losses: reads transitions through ``tensor_keys`` and runs the CVAE's modules.

    Subclasses implement ``forward``. Not part of the public API.
    """

    _AcceptedKeys = TransitionKeys  # remappable with set_keys
    default_keys = TransitionKeys
    tensor_keys: TransitionKeys
    cvae: CVAE

    #: The world models a subclass accepts (the MMD loss also takes an ensemble).
    _accepted_models: tuple[type, ...] = (CVAE,)
    _model_attribute = "cvae"  # the MMD loss, which takes any adaptable world model: world_model

    def __init__(self, cvae: CVAE, *, reduction: str = "mean") -> None:
        super().__init__()
        if not isinstance(cvae, self._accepted_models):
            names = " or ".join(cls.__name__ for cls in self._accepted_models)
            raise TypeError(f"{type(self).__name__} expects a {names}, got {type(cvae).__name__}.")
        if reduction not in ("mean", "sum", "none"):
            raise ValueError(f"reduction must be one of 'mean', 'sum', 'none', got {reduction!r}.")
        setattr(self, self._model_attribute, cvae)
        self.reduction = reduction

    def _init_decoder_terms(self, num_samples: int, bound_coeff: float) -> None:
        # Shared by the losses that score the decoder (eqs. 7 and 9).
        if num_samples < 1:
            raise ValueError(f"num_samples must be >= 1, got {num_samples}.")
        self.num_samples = num_samples
        self.register_coeff_buffer("bound_coeff", bound_coeff)

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass  # no value estimator

    @property
    def in_keys(self) -> list[NestedKey]:
        keys = self.tensor_keys
        return [keys.observation, keys.action, keys.next_observation, keys.reward]

    def _inputs(self, tensordict: TensorDictBase, *, with_targets: bool = True) -> TensorDictBase:
        """Validated copy of the inputs under the CVAE's own keys (the caller's td is never written)."""
        where = type(self).__name__
        cvae, keys = getattr(self, self._model_attribute), self.tensor_keys
        obs = check_tensor(tensordict, keys.observation, last_dim=cvae.observation_dim, where=where)
        batch = obs.shape[:-1]
        entries = {
            cvae.observation_key: obs,
            cvae.action_key: check_tensor(
                tensordict, keys.action, last_dim=cvae.action_dim, where=where, batch_shape=batch
            ),
        }
        if with_targets:
            entries[cvae.next_observation_key] = check_tensor(
                tensordict,
                keys.next_observation,
                last_dim=cvae.observation_dim,
                where=where,
                batch_shape=batch,
            )
            entries[cvae.reward_key] = check_tensor(
                tensordict, keys.reward, last_dim=1, where=where, batch_shape=batch
            )
        out = TensorDict(batch_size=batch, device=obs.device)
        for key, value in entries.items():
            out.set(key, value)
        return out

    def _decoder_nll(
        self, td: TensorDictBase, latent_loc: torch.Tensor, latent_scale: torch.Tensor
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """−(1/n) Σ_i log p_φ(x | z_i, y) with z_i = μ + σ·ε_i (reparameterised, eqs. 7 and 9).

        ``td`` holds the condition and target; ``n`` is ``self.num_samples``. Returns the NLL
        ``[*batch]`` and the decoder outputs both losses report: ``loss_bounds`` (the weighted
        log-variance bound penalty) and the detached ``mse`` of the decoder means.
        """
        num_samples = self.num_samples
        eps = torch.randn(
            (num_samples, *latent_loc.shape), dtype=latent_loc.dtype, device=latent_loc.device
        )
        condition = td.get(CONDITION_KEY)
        dec_loc, dec_scale = self.cvae.decoder.module(
            latent_loc + latent_scale * eps, condition.expand(num_samples, *condition.shape)
        )
        target = td.get(TARGET_KEY)
        return gaussian_nll(target, dec_loc, dec_scale).mean(0), {
            "loss_bounds": self.bound_coeff * self.cvae.decoder_bound_penalty(),
            "mse": (dec_loc.detach() - target).pow(2).mean(),
        }

    def _reduce(self, value: torch.Tensor, tensordict: TensorDictBase) -> torch.Tensor:
        return self._reduce_loss(
            value, tensordict if tensordict.batch_size == value.shape else None
        )
