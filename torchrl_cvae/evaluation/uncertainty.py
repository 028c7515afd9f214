"""Per-sample uncertainty signals of a world model's one-step prediction; its predictive Gaussian.

Used by the calibration harness (:mod:`torchrl_cvae.analysis.calibrate_world_model`), which scores each
signal against the simulator's true error. Every signal is one number per (s, a), higher meaning
less trust; they are computed in the model's standardised target units x = [Δs, r], averaged over
the target's dimensions, so that the state and reward parts weigh alike.

CVAE signals (the paper names uncertainty for one CVAE as future work, §6):

* ``decoder_variance``: the decoder's own variance σ_φ², averaged over the latent draws
  (aleatoric: the noise the model believes is in the data);
* ``prior_variance``: the prior's variance over the latent dims;
* ``latent_spread``: the variance of the decoder means across K draws z ~ p(z|s,a) (a one-model
  epistemic proxy);
* ``latent_gjs``: the mean geometric Jensen-Shannon divergence between the K decoded Gaussians
  (MACURA's score, over latent draws instead of ensemble members);
* ``encoder_kl``: KL(q(z|s,a,x̂) ‖ p(z|s,a)) on the model's own sample x̂ (needs no real outcome).

Ensemble signals (the published gates' references), over the elites:

* ``disagreement``: the variance of the elites' means;
* ``gjs``: the mean pairwise geometric Jensen-Shannon divergence (MACURA);
* ``aleatoric_variance``: the elites' mean variance.

Both return ``("predictive", "loc"/"scale")``: a moment-matched Gaussian of s_{t+1} in real
units (mixture over the latent draws or the elites), for coverage and NLL of the true next state.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

import torch
from tensordict import TensorDict

from torchrl_cvae.modules.cvae import (
    CONDITION_KEY,
    CVAE,
    DECODER_LOC,
    DECODER_SCALE,
    LATENT_KEY,
    POSTERIOR_LOC,
    POSTERIOR_SCALE,
    PRIOR_LOC,
    PRIOR_SCALE,
    TARGET_KEY,
)
from torchrl_cvae.modules.ensemble import GaussianEnsemble
from torchrl_cvae.modules.protocols import UncertaintyModel
from torchrl_cvae.objectives.functional import gaussian_kl, geometric_js

__all__ = [
    "CVAE_GATE_SIGNAL",
    "CVAE_SIGNALS",
    "ENSEMBLE_GATE_SIGNAL",
    "ENSEMBLE_SIGNALS",
    "cvae_uncertainty",
    "ensemble_uncertainty",
    "uncertainty_signal",
]

CVAE_SIGNALS = ("decoder_variance", "prior_variance", "latent_spread", "latent_gjs", "encoder_kl")
"""The signal keys of :func:`cvae_uncertainty`."""
ENSEMBLE_SIGNALS = ("disagreement", "gjs", "aleatoric_variance")
"""The signal keys of :func:`ensemble_uncertainty`."""
#: A rollout gate's signal when none is named. The ensemble's is MACURA's. The CVAE's ranked the
#: true error best in calibration on Reacher and Hopper, and near the best on InvertedPendulum
#: (README, "Beyond the paper"); ``latent_gjs``, MACURA's score over latent draws, was at chance
#: on all three.
CVAE_GATE_SIGNAL = "decoder_variance"
"""The CVAE's rollout-gate signal when none is named."""
ENSEMBLE_GATE_SIGNAL = "gjs"
"""The ensemble's rollout-gate signal when none is named: MACURA's."""


def _check(observation: torch.Tensor, action: torch.Tensor, obs_dim: int, act_dim: int) -> None:
    if observation.ndim != 2 or observation.shape[-1] != obs_dim:
        raise ValueError(f"observation must be [N, {obs_dim}], got {list(observation.shape)}.")
    if action.shape != (observation.shape[0], act_dim):
        raise ValueError(
            f"action must be [{observation.shape[0]}, {act_dim}], got {list(action.shape)}."
        )


def _mean_pairwise_gjs(loc: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    # loc, scale [K, N, d] -> [N]: mean GJS over the K(K-1)/2 pairs, per dimension
    pairs = list(itertools.combinations(range(loc.shape[0]), 2))
    i, j = (torch.tensor(index, device=loc.device) for index in zip(*pairs))
    return geometric_js(loc[i], scale[i], loc[j], scale[j]).mean(0) / loc.shape[-1]


def _predictive(
    observation: torch.Tensor, loc: torch.Tensor, var: torch.Tensor, normalizer
) -> TensorDict:
    # K Gaussians of standardised x [K, N, d] -> one moment-matched Gaussian of s' in real units
    mean = loc.mean(0)
    total_var = var.mean(0) + loc.var(0, unbiased=False)
    real_mean = normalizer.denormalize(mean)
    real_scale = total_var.sqrt() * normalizer.std  # std stays 1 when standardising is off
    return TensorDict(
        loc=observation + real_mean[..., :-1],
        scale=real_scale[..., :-1],
        batch_size=observation.shape[:1],
    )


@torch.no_grad()
def cvae_uncertainty(
    cvae: CVAE,
    observation: torch.Tensor,
    action: torch.Tensor,
    *,
    num_draws: int = 8,
    signals: Sequence[str] | None = None,
) -> TensorDict:
    """The CVAE's signals (module docstring) for the transitions ``(observation, action)``.

    Args:
        cvae: a trained :class:`~torchrl_cvae.modules.CVAE` (normalisers fitted).
        observation: ``[N, obs_dim]`` states, action: ``[N, act_dim]`` actions.

    Keyword Args:
        num_draws: K, latent draws z ~ p(z|s,a) per transition (at least 2). Default: ``8``.
        signals: compute only these of :data:`CVAE_SIGNALS` (a rollout gate needs one; the
            prior's variance needs no decoding, the decoder's no encoder and no pairwise
            divergences). They equal the same keys of the full computation under the same RNG
            state. Default: ``None``, all of them and the predictive Gaussian.

    Returns:
        A TensorDict ``[N]`` with the :data:`CVAE_SIGNALS` and ``("predictive", "loc"/"scale")``,
        or only the requested ``signals``.

    Examples:
        >>> cvae = CVAE(3, 1, encoder_cells=(8,), prior_cells=(8,), decoder_cells=(8,))
        >>> out = cvae_uncertainty(cvae, torch.randn(5, 3), torch.randn(5, 1), num_draws=4)
        >>> out["latent_spread"].shape, out["predictive", "scale"].shape
        (torch.Size([5]), torch.Size([5, 3]))
        >>> sorted(cvae_uncertainty(cvae, torch.randn(5, 3), torch.randn(5, 1),
        ...                         signals=["decoder_variance"]).keys())
        ['decoder_variance']
    """
    _check(observation, action, cvae.observation_dim, cvae.action_dim)
    if num_draws < 2:
        raise ValueError(f"num_draws must be >= 2 (the spread needs two draws), got {num_draws}.")
    wanted = set(CVAE_SIGNALS if signals is None else signals)
    if not wanted:
        raise ValueError("signals must name at least one signal, or be None for all of them.")
    if not wanted <= set(CVAE_SIGNALS):
        raise ValueError(
            f"unknown CVAE signals {sorted(wanted - set(CVAE_SIGNALS))}; choose from "
            f"{list(CVAE_SIGNALS)}."
        )
    n = observation.shape[0]
    td = TensorDict({cvae.observation_key: observation, cvae.action_key: action}, batch_size=[n])
    td = cvae.prior(cvae.condition(td))
    prior_loc, prior_scale = td.get(PRIOR_LOC), td.get(PRIOR_SCALE)
    values = {}
    if "prior_variance" in wanted:
        values["prior_variance"] = prior_scale.pow(2).mean(-1)
    if wanted == {"prior_variance"}:
        return TensorDict(values, batch_size=[n])  # no latent draw needed
    z = prior_loc + prior_scale * torch.randn(num_draws, *prior_loc.shape, device=prior_loc.device)
    decoded = cvae.decoder(
        TensorDict(
            {LATENT_KEY: z, CONDITION_KEY: td.get(CONDITION_KEY).expand(num_draws, -1, -1)},
            batch_size=[num_draws, n],
        )
    )
    loc, scale = decoded.get(DECODER_LOC), decoded.get(DECODER_SCALE)  # [K, N, d]
    if "decoder_variance" in wanted:
        values["decoder_variance"] = scale.pow(2).mean((0, 2))
    if "latent_spread" in wanted:
        values["latent_spread"] = loc.var(0, unbiased=False).mean(-1)
    if "latent_gjs" in wanted:
        values["latent_gjs"] = _mean_pairwise_gjs(loc, scale)
    if "encoder_kl" in wanted:
        # The encoder on the model's own sample x̂ of the first draw: no real outcome needed.
        x_hat = loc[0] + scale[0] * torch.randn_like(loc[0])
        posterior = cvae.encoder(td.clone(False).set(TARGET_KEY, x_hat))
        values["encoder_kl"] = gaussian_kl(
            posterior.get(POSTERIOR_LOC), posterior.get(POSTERIOR_SCALE), prior_loc, prior_scale
        )
    out = TensorDict({key: values[key] for key in CVAE_SIGNALS if key in values}, batch_size=[n])
    if signals is None:
        out["predictive"] = _predictive(observation, loc, scale.pow(2), cvae.target_normalizer)
    return out


@torch.no_grad()
def ensemble_uncertainty(
    ensemble: GaussianEnsemble, observation: torch.Tensor, action: torch.Tensor
) -> TensorDict:
    """The ensemble's signals (module docstring) over its elites, for ``(observation, action)``.

    Args:
        ensemble: a trained :class:`~torchrl_cvae.modules.GaussianEnsemble` (at least 2 elites).
        observation: ``[N, obs_dim]`` states, action: ``[N, act_dim]`` actions.

    Returns:
        A TensorDict ``[N]``: the :data:`ENSEMBLE_SIGNALS` and ``("predictive", "loc"/"scale")``.

    Examples:
        >>> ens = GaussianEnsemble(3, 1, num_members=3, num_elites=2, num_cells=(8,),
        ...                        weight_decays=(1e-4, 1e-4))
        >>> out = ensemble_uncertainty(ens, torch.randn(5, 3), torch.randn(5, 1))
        >>> sorted(k for k in out.keys() if k != "predictive")
        ['aleatoric_variance', 'disagreement', 'gjs']
    """
    _check(observation, action, ensemble.observation_dim, ensemble.action_dim)
    if ensemble.num_elites < 2:
        raise ValueError("ensemble_uncertainty needs at least 2 elites to measure disagreement.")
    loc, log_var = ensemble(ensemble.condition(observation, action))
    loc, var = loc[ensemble.elites], log_var[ensemble.elites].exp()  # [E, N, d]
    signals = dict(
        disagreement=loc.var(0, unbiased=False).mean(-1),
        gjs=_mean_pairwise_gjs(loc, var.sqrt()),
        aleatoric_variance=var.mean((0, 2)),
    )
    out = TensorDict(signals, batch_size=[observation.shape[0]])
    out["predictive"] = _predictive(observation, loc, var, ensemble.target_normalizer)
    return out


def uncertainty_signal(
    world_model: UncertaintyModel,
    signal: str,
    *,
    num_draws: int = 8,
    chunk_size: int = 4096,
) -> Callable[[torch.Tensor, torch.Tensor], torch.Tensor]:
    """``(observation, action) -> [N]``: one named signal of ``world_model``, for a rollout gate.

    Args:
        world_model: any :class:`~torchrl_cvae.modules.protocols.UncertaintyModel` (the
            :class:`~torchrl_cvae.modules.CVAE`, the :class:`~torchrl_cvae.modules.GaussianEnsemble`).
        signal: one of its ``uncertainty_signals``.

    Keyword Args:
        num_draws: latent draws of the CVAE's signals. Default: ``8``.
        chunk_size: transitions computed at a time. A gate scores a whole rollout batch
            (MBPO's: 100,000) K times over; in one piece its activations are hundreds of MB and
            the element-wise work is bound by memory bandwidth, in chunks of 4,096 they stay in
            cache (``benchmarks/gate_signal_throughput.py``). Default: ``4096``.

    Examples:
        >>> cvae = CVAE(3, 1, encoder_cells=(8,), prior_cells=(8,), decoder_cells=(8,))
        >>> score = uncertainty_signal(cvae, "latent_gjs", num_draws=4)
        >>> score(torch.randn(5, 3), torch.randn(5, 1)).shape
        torch.Size([5])
    """
    if not isinstance(world_model, UncertaintyModel):
        raise TypeError(
            f"{type(world_model).__name__} has no uncertainty signals: a world model for a gate "
            "implements torchrl_cvae.modules.protocols.UncertaintyModel."
        )
    names = world_model.uncertainty_signals

    def compute(observation: torch.Tensor, action: torch.Tensor) -> TensorDict:
        return world_model.uncertainty(observation, action, num_draws=num_draws, signals=(signal,))

    if signal not in names:
        raise ValueError(
            f"{type(world_model).__name__} has no uncertainty signal {signal!r}; choose from "
            f"{list(names)}."
        )
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}.")

    def score(observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        if observation.shape[0] <= chunk_size:  # one piece (and an empty batch as before)
            return compute(observation, action)[signal]
        chunks = zip(observation.split(chunk_size), action.split(chunk_size))
        return torch.cat([compute(o, a)[signal] for o, a in chunks])

    return score
