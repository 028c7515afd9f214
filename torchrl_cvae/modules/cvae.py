"""The conditional VAE: encoder q(z|s,a,Δs,r), prior p(z|s,a), decoder p(Δs,r|z,s,a) as TensorDictModules.

Tensordict key schema (the inputs it reads and the keys its modules write):

===============================  ==========================================================
key                              meaning
===============================  ==========================================================
``observation``, ``action``      s_t, a_t (inputs; names configurable)
``("next", "observation")``      s_{t+1} (input, training only)
``("next", "reward")``           r_{t+1} (input, training only)
``("cvae", "condition")``        standardised y = [s_t, a_t]
``("cvae", "target")``           standardised x = [Δs_{t+1}, r_{t+1}]
``("posterior", "loc"/"scale")`` q_θ(z | y, x)            (encoder)
``("prior", "loc"/"scale")``     p_θ̂(z | y)               (prior)
``"latent"``                     z (sampled from the posterior in training, the prior in imagination)
``("decoder", "loc"/"scale")``   p_φ(x | z, y), in standardised target units
``("prediction", "target")``     a sample (or the mean) of x, standardised
``("prediction", "observation")`` s_t + Δs in real units
``("prediction", "reward")``     r in real units
===============================  ==========================================================

Predictions live in their own namespace, so they never overwrite ground truth.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from tensordict.utils import NestedKey
from torch import nn

# Re-exported: the prediction keys used to live here.
from torchrl_cvae._keys import PREDICTED_OBSERVATION, PREDICTED_REWARD, PREDICTED_TARGET
from torchrl_cvae.modules.gaussian_mlp import GaussianMLP, sampling_is_random
from torchrl_cvae.modules.normalizer import Normalizer

CONDITION_KEY = ("cvae", "condition")
TARGET_KEY = ("cvae", "target")
POSTERIOR_LOC, POSTERIOR_SCALE = ("posterior", "loc"), ("posterior", "scale")
PRIOR_LOC, PRIOR_SCALE = ("prior", "loc"), ("prior", "scale")
LATENT_KEY = "latent"
DECODER_LOC, DECODER_SCALE = ("decoder", "loc"), ("decoder", "scale")

__all__ = [
    "CVAE",
    "CONDITION_KEY",
    "DECODER_LOC",
    "DECODER_SCALE",
    "LATENT_KEY",
    "POSTERIOR_LOC",
    "POSTERIOR_SCALE",
    "PREDICTED_OBSERVATION",
    "PREDICTED_REWARD",
    "PREDICTED_TARGET",
    "PRIOR_LOC",
    "PRIOR_SCALE",
    "TARGET_KEY",
    "sampling_is_random",
]


class _GaussianSample(nn.Module):
    # Reparameterised sample under RANDOM (or no) exploration type, the mean otherwise; the noise
    # comes from the CVAE's generator when it has one (CVAE.generator), else the global one.
    def __init__(self) -> None:
        super().__init__()
        self.generator: torch.Generator | None = None

    def forward(self, loc: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
        if sampling_is_random():
            return loc + scale * normal_noise(loc, self.generator)
        return loc


def normal_noise(like: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
    """Standard normal noise shaped like ``like``, from ``generator`` (``None``: the global one)."""
    if generator is None:
        return torch.randn_like(like)
    return torch.randn(like.shape, dtype=like.dtype, device=like.device, generator=generator)


def _latent_feature(loc: torch.Tensor, scale: torch.Tensor, feature: str) -> torch.Tensor:
    return loc if feature == "mean" else loc + scale * torch.randn_like(loc)


class _ConditionBuilder(nn.Module):
    def __init__(self, normalizer: Normalizer) -> None:
        super().__init__()
        self.normalizer = normalizer

    @staticmethod
    def raw(observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """y = [s, a] before standardisation (what the normaliser is fitted on)."""
        return torch.cat([observation, action], dim=-1)

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.normalizer(self.raw(observation, action))


class _TargetBuilder(nn.Module):
    def __init__(self, normalizer: Normalizer) -> None:
        super().__init__()
        self.normalizer = normalizer

    @staticmethod
    def raw(
        observation: torch.Tensor, next_observation: torch.Tensor, reward: torch.Tensor
    ) -> torch.Tensor:
        """x = [Δs, r] before standardisation (what the normaliser is fitted on)."""
        return torch.cat([next_observation - observation, reward], dim=-1)

    def forward(
        self, observation: torch.Tensor, next_observation: torch.Tensor, reward: torch.Tensor
    ) -> torch.Tensor:
        return self.normalizer(self.raw(observation, next_observation, reward))


class _PredictionDecoder(nn.Module):
    # Standardised x -> (s + Δs, r) in real units (eq. 6).
    def __init__(self, normalizer: Normalizer) -> None:
        super().__init__()
        self.normalizer = normalizer

    def forward(
        self, observation: torch.Tensor, target: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        x = self.normalizer.denormalize(target)
        return observation + x[..., :-1], x[..., -1:]


class CVAE(TensorDictModuleBase):
    """Conditional VAE world model of the paper (eqs. 5-6), built from TensorDictModules.

    It holds five TensorDictModules (see the module docstring for the key schema):
    ``condition`` and ``target`` (standardised inputs and targets, with the normalisers),
    ``encoder`` q_θ(z|s,a,Δs,r), ``prior`` p_θ̂(z|s,a) and ``decoder`` p_φ(Δs,r|z,s,a). The
    networks are :class:`~torchrl_cvae.modules.GaussianMLP` (SiLU, bounded variance).

    ``forward`` is the training path (posterior sample -> decoder); :attr:`step_module` is the
    imagination path used by :class:`~torchrl_cvae.CVAEWorldModel` (prior sample -> decoder ->
    ``("prediction", "observation")``, ``("prediction", "reward")``). Both sample z and x under
    ``ExplorationType.RANDOM`` (or no exploration type set) and use the means otherwise.

    Args:
        observation_dim: dim(s).
        action_dim: dim(a).

    Keyword Args:
        latent_dim: dim(z); default ``observation_dim + action_dim`` (paper §5.1).
        encoder_cells: hidden widths of the encoder. Default: 3 × 200.
        prior_cells: hidden widths of the prior. Default: 3 × 200.
        decoder_cells: hidden widths of the decoder. Default: 2 × 200.
        activation_class: hidden activation. Default: :class:`torch.nn.SiLU`.
        min_log_var / max_log_var: initial log-variance bounds of every head. Default: -10 / 0.5.
        normalize_targets: standardise x = (Δs, r) as well as (s, a). Default: ``True``.
        observation_key / action_key: root keys of s and a. Default: ``"observation"`` / ``"action"``.
        next_observation_key / reward_key: keys of s' and r. Default: ``("next", "observation")`` /
            ``("next", "reward")``.

    Examples:
        >>> from tensordict import TensorDict
        >>> cvae = CVAE(3, 1, encoder_cells=(16,), prior_cells=(16,), decoder_cells=(16,))
        >>> td = TensorDict(observation=torch.randn(5, 3), action=torch.randn(5, 1), batch_size=[5])
        >>> out = cvae.step_module(td)
        >>> out["prediction", "observation"].shape, out["prediction", "reward"].shape
        (torch.Size([5, 3]), torch.Size([5, 1]))
    """

    def __init__(
        self,
        observation_dim: int,
        action_dim: int,
        *,
        latent_dim: int | None = None,
        encoder_cells: Sequence[int] = (200, 200, 200),
        prior_cells: Sequence[int] = (200, 200, 200),
        decoder_cells: Sequence[int] = (200, 200),
        activation_class: type[nn.Module] = nn.SiLU,
        min_log_var: float = -10.0,
        max_log_var: float = 0.5,
        normalize_targets: bool = True,
        observation_key: NestedKey = "observation",
        action_key: NestedKey = "action",
        next_observation_key: NestedKey = ("next", "observation"),
        reward_key: NestedKey = ("next", "reward"),
    ) -> None:
        super().__init__()
        if observation_dim <= 0 or action_dim <= 0:
            raise ValueError(
                f"observation_dim and action_dim must be positive, got {observation_dim}, {action_dim}."
            )
        latent_dim = observation_dim + action_dim if latent_dim is None else latent_dim
        if latent_dim <= 0:
            raise ValueError(f"latent_dim must be positive, got {latent_dim}.")
        self.observation_dim, self.action_dim, self.latent_dim = (
            observation_dim,
            action_dim,
            latent_dim,
        )
        self.observation_key, self.action_key = observation_key, action_key
        self.next_observation_key, self.reward_key = next_observation_key, reward_key
        condition_dim, target_dim = observation_dim + action_dim, observation_dim + 1
        self.condition_dim, self.target_dim = condition_dim, target_dim
        heads = dict(
            activation_class=activation_class, min_log_var=min_log_var, max_log_var=max_log_var
        )

        condition_normalizer = Normalizer(condition_dim)
        target_normalizer = Normalizer(target_dim, enabled=normalize_targets)
        self.condition = TensorDictModule(
            _ConditionBuilder(condition_normalizer),
            in_keys=[observation_key, action_key],
            out_keys=[CONDITION_KEY],
        )
        self.target = TensorDictModule(
            _TargetBuilder(target_normalizer),
            in_keys=[observation_key, next_observation_key, reward_key],
            out_keys=[TARGET_KEY],
        )
        self.encoder = TensorDictModule(
            GaussianMLP(condition_dim + target_dim, latent_dim, num_cells=encoder_cells, **heads),
            in_keys=[CONDITION_KEY, TARGET_KEY],
            out_keys=[POSTERIOR_LOC, POSTERIOR_SCALE],
        )
        self.prior = TensorDictModule(
            GaussianMLP(condition_dim, latent_dim, num_cells=prior_cells, **heads),
            in_keys=[CONDITION_KEY],
            out_keys=[PRIOR_LOC, PRIOR_SCALE],
        )
        self.decoder = TensorDictModule(
            GaussianMLP(latent_dim + condition_dim, target_dim, num_cells=decoder_cells, **heads),
            in_keys=[LATENT_KEY, CONDITION_KEY],
            out_keys=[DECODER_LOC, DECODER_SCALE],
        )
        sample_posterior = TensorDictModule(
            _GaussianSample(), in_keys=[POSTERIOR_LOC, POSTERIOR_SCALE], out_keys=[LATENT_KEY]
        )
        sample_prior = TensorDictModule(
            _GaussianSample(), in_keys=[PRIOR_LOC, PRIOR_SCALE], out_keys=[LATENT_KEY]
        )
        sample_target = TensorDictModule(
            _GaussianSample(), in_keys=[DECODER_LOC, DECODER_SCALE], out_keys=[PREDICTED_TARGET]
        )
        predict = TensorDictModule(
            _PredictionDecoder(target_normalizer),
            in_keys=[observation_key, PREDICTED_TARGET],
            out_keys=[PREDICTED_OBSERVATION, PREDICTED_REWARD],
        )
        self.__dict__["_samplers"] = (
            sample_posterior.module,
            sample_prior.module,
            sample_target.module,
        )
        # The two paths reuse the modules above; they are kept out of the module tree so the
        # state dict lists every parameter once.
        self.__dict__["_training_path"] = TensorDictSequential(
            self.condition, self.target, self.encoder, sample_posterior, self.decoder
        )
        self.__dict__["_step_module"] = TensorDictSequential(
            self.condition, self.prior, sample_prior, self.decoder, sample_target, predict
        )
        self.in_keys = [observation_key, action_key, next_observation_key, reward_key]
        self.out_keys = list(self._training_path.out_keys)

    @property
    def generator(self) -> torch.Generator | None:
        """The generator of every sample the CVAE draws (latents and predictions); ``None``, the
        default, uses torch's global one. :meth:`LearnedModelEnv.set_seed` sets it."""
        return self._samplers[0].generator

    @generator.setter
    def generator(self, generator: torch.Generator | None) -> None:
        for sampler in self._samplers:
            sampler.generator = generator

    @property
    def condition_normalizer(self) -> Normalizer:
        """Standardises y = [s, a]."""
        return self.condition.module.normalizer

    @property
    def target_normalizer(self) -> Normalizer:
        """Standardises x = [Δs, r] (identity when ``normalize_targets=False``)."""
        return self.target.module.normalizer

    @property
    def step_module(self) -> TensorDictSequential:
        """Imagination path: (s, a) -> prior -> z -> decoder -> (s + Δs, r) under ``"prediction"``."""
        return self._step_module

    def fit_normalizers(self, tensordict: TensorDictBase) -> None:
        """Refit both normalisers on a batch of real transitions (docs/method.md §4, step 1)."""
        obs = tensordict.get(self.observation_key)
        self.condition_normalizer.fit(
            self.condition.module.raw(obs, tensordict.get(self.action_key))
        )
        self.target_normalizer.fit(
            self.target.module.raw(
                obs, tensordict.get(self.next_observation_key), tensordict.get(self.reward_key)
            )
        )

    # ------------------------------------------------- what other parts ask of a world model
    #: :class:`~torchrl_cvae.modules.protocols.UncertaintyModel`: the signals of
    #: :func:`~torchrl_cvae.evaluation.cvae_uncertainty`. The gate's default ranked the true error
    #: best in calibration on Reacher and Hopper and near the best on InvertedPendulum
    #: (docs: Beyond the paper); ``latent_gjs``, MACURA's score over latent draws, was at chance.
    uncertainty_signals = (
        "decoder_variance",
        "prior_variance",
        "latent_spread",
        "latent_gjs",
        "encoder_kl",
    )
    default_gate_signal = "decoder_variance"
    #: :class:`~torchrl_cvae.modules.protocols.AdaptableWorldModel`: eq. 10 is MMD² itself.
    mmd_root = False

    def uncertainty(
        self,
        observation: torch.Tensor,
        action: torch.Tensor,
        *,
        num_draws: int = 8,
        signals: Sequence[str] | None = None,
    ) -> TensorDictBase:
        """:func:`~torchrl_cvae.evaluation.cvae_uncertainty` of ``(observation, action)``."""
        from torchrl_cvae.evaluation.uncertainty import cvae_uncertainty

        return cvae_uncertainty(self, observation, action, num_draws=num_draws, signals=signals)

    def adaptation_features(
        self,
        real: TensorDictBase,
        simulated: TensorDictBase,
        *,
        feature: str = "mean",
        update: str = "prior",
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The paper's eq. 10 features, ``[N, latent_dim]`` each: z_e ~ q_θ(z|s,a,Δs,r) of real
        transitions and z_m ~ p_θ̂(z|s,a) of simulated ``(s, a)``; ``feature`` is ``"mean"``
        (latent means) or ``"sample"``; with ``update="prior"`` z_e carries no gradient."""
        real = self.condition(real)
        with torch.set_grad_enabled(update == "prior_and_encoder" and torch.is_grad_enabled()):
            real = self.encoder(self.target(real))
            z_real = _latent_feature(real.get(POSTERIOR_LOC), real.get(POSTERIOR_SCALE), feature)
        simulated = self.prior(self.condition(simulated))
        z_model = _latent_feature(simulated.get(PRIOR_LOC), simulated.get(PRIOR_SCALE), feature)
        return z_real.flatten(0, -2), z_model.flatten(0, -2)

    def adaptation_parameters(self, update: str = "prior") -> list[nn.Parameter]:
        """The prior's parameters, and the encoder's with ``update="prior_and_encoder"``."""
        params = [*self.prior.parameters()]
        if update == "prior_and_encoder":
            params += [*self.encoder.parameters()]
        return params

    def decoder_bound_penalty(self) -> torch.Tensor:
        """MBPO's log-variance bound penalty of the decoder head."""
        return self.decoder.module.bound_penalty()

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Training path: condition, target, posterior, z ~ q, decoder parameters."""
        return self._training_path(tensordict)
