"""MBPO's probabilistic ensemble world model: E Gaussian MLPs evaluated in one batched computation.

References: Janner et al. 2019, "When to Trust Your Model: Model-Based Policy Optimization",
arXiv:1906.08253 (MBPO); Chua et al. 2018, "Deep Reinforcement Learning in a Handful of Trials using
Probabilistic Dynamics Models", arXiv:1805.12114 (PETS, probabilistic ensembles).

Layout: layer ``l`` of all members is one weight tensor ``[E, in_l, out_l]`` and one bias
``[E, 1, out_l]``; a forward pass is a chain of :func:`torch.baddbmm` over inputs ``[E, N, in_l]``,
so the members never run in a Python loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torch import nn
from torch.nn import functional as F

from torchrl_cvae._keys import (
    PREDICTED_MEMBER,
    PREDICTED_OBSERVATION,
    PREDICTED_REWARD,
    PREDICTED_TARGET,
)
from torchrl_cvae.modules.gaussian_mlp import (
    log_var_bound_penalty,
    sampling_is_random,
    soft_clamp_log_var,
)
from torchrl_cvae.modules.cvae import normal_noise
from torchrl_cvae.modules.normalizer import Normalizer

#: MBPO's L2 weight decay of the four hidden layers and the output layer.
MBPO_WEIGHT_DECAYS: tuple[float, ...] = (2.5e-5, 5e-5, 7.5e-5, 7.5e-5, 1e-4)
ROLLOUT_MODES = ("sampled", "all")


class _EnsembleStep(nn.Module):
    # (s, a) -> (s', r, x, member) through the ensemble; kept out of the ensemble's module tree.
    def __init__(self, ensemble: GaussianEnsemble) -> None:
        super().__init__()
        self.__dict__["ensemble"] = ensemble

    def forward(
        self, observation: torch.Tensor, action: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        return self.ensemble.predict(observation, action)


class GaussianEnsemble(nn.Module):
    """MBPO's world model: an ensemble of probabilistic MLPs ``(s, a) -> N(Δs, r)``, elites, bounds.

    Each member maps the standardised ``[s, a]`` through ``len(num_cells)`` hidden layers (SiLU, the
    swish of MBPO) to the mean and the log-variance of the standardised target ``x = [Δs, r]``. The
    log-variance is soft-clamped between learnable bounds shared by all members
    (:func:`~torchrl_cvae.modules.gaussian_mlp.soft_clamp_log_var`, initialised at
    ``max_log_var``/``min_log_var``); :meth:`bound_penalty` and :meth:`weight_decay_loss` (MBPO's
    per-layer L2, ``Σ_l c_l ½‖W_l‖²`` over all members, biases excluded) are the two regularisers of
    the training loss (:class:`~torchrl_cvae.objectives.EnsembleNLLLoss`).

    :attr:`step_module` is the imagination path used by :class:`~torchrl_cvae.EnsembleWorldModel`.
    It reads ``observation`` and ``action`` and writes ``("prediction", "observation")`` (s + Δs),
    ``("prediction", "reward")``, ``("prediction", "target")`` (standardised x) and
    ``("prediction", "member")``. Each row draws one of the :attr:`elites` uniformly at random (in
    every exploration mode, as MBPO does); under ``ExplorationType.RANDOM`` (or none set) x is
    sampled from that member's Gaussian, otherwise its mean is returned.
    ``rollout_mode="sampled"`` (default) computes only the drawn member of each row: rows are
    sorted by elite slot and packed into a padded ``[num_elites, max_rows_per_elite, ·]`` block,
    so one batched pass over the elites does it. ``rollout_mode="all"`` computes every member for
    every row and then picks (what MBPO's code pays, ``num_members``/``num_elites`` times the
    work). Both consume the random stream the same way, so under one seed they draw the same
    members and the same noise.

    Args:
        observation_dim: dim(s).
        action_dim: dim(a).

    Keyword Args:
        num_members: ensemble size E. Default: ``7``.
        num_elites: members used in rollouts, chosen by the trainer. Default: ``5``.
        num_cells: hidden widths, the same for every member. Default: ``4 × 200``.
        activation_class: hidden activation. Default: :class:`torch.nn.SiLU`.
        weight_decays: L2 coefficient of each layer (hidden layers, then the output layer). Default:
            MBPO's ``(2.5e-5, 5e-5, 7.5e-5, 7.5e-5, 1e-4)``; required when ``num_cells`` has another
            length.
        min_log_var / max_log_var: initial log-variance bounds. Default: ``-10`` / ``0.5``.
        learn_bounds: make the bounds parameters. Default: ``True``.
        normalize_targets: standardise x = (Δs, r) as well as (s, a). Default: ``True``.
        rollout_mode: ``"sampled"`` or ``"all"``, see above. Default: ``"sampled"``.
        observation_key / action_key / next_observation_key / reward_key: as for
            :class:`~torchrl_cvae.modules.CVAE`.

    Examples:
        >>> from tensordict import TensorDict
        >>> ens = GaussianEnsemble(3, 1, num_members=4, num_elites=2, num_cells=(16,),
        ...                        weight_decays=(1e-4, 1e-4))
        >>> td = TensorDict(observation=torch.randn(5, 3), action=torch.randn(5, 1), batch_size=[5])
        >>> out = ens.step_module(td)
        >>> out["prediction", "observation"].shape, out["prediction", "reward"].shape
        (torch.Size([5, 3]), torch.Size([5, 1]))
        >>> ens.features(td["observation"], td["action"]).shape  # per member, last hidden layer
        torch.Size([4, 5, 16])
    """

    def __init__(
        self,
        observation_dim: int,
        action_dim: int,
        *,
        num_members: int = 7,
        num_elites: int = 5,
        num_cells: Sequence[int] = (200, 200, 200, 200),
        activation_class: type[nn.Module] = nn.SiLU,
        weight_decays: Sequence[float] | None = None,
        min_log_var: float = -10.0,
        max_log_var: float = 0.5,
        learn_bounds: bool = True,
        normalize_targets: bool = True,
        rollout_mode: str = "sampled",
        observation_key: NestedKey = "observation",
        action_key: NestedKey = "action",
        next_observation_key: NestedKey = ("next", "observation"),
        reward_key: NestedKey = ("next", "reward"),
    ) -> None:
        super().__init__()
        if observation_dim <= 0 or action_dim <= 0:
            raise ValueError(
                "observation_dim and action_dim must be positive, got "
                f"{observation_dim}, {action_dim}."
            )
        if num_members < 1 or not 1 <= num_elites <= num_members:
            raise ValueError(
                f"need num_members >= 1 and 1 <= num_elites <= num_members, got num_members="
                f"{num_members}, num_elites={num_elites}."
            )
        num_cells = tuple(int(c) for c in num_cells)
        if not num_cells or min(num_cells) <= 0:
            raise ValueError(
                f"num_cells must be a non-empty list of positive widths, got {num_cells}."
            )
        if weight_decays is None:
            if len(num_cells) + 1 != len(MBPO_WEIGHT_DECAYS):
                raise ValueError(
                    "MBPO's default weight_decays are for 4 hidden layers; pass "
                    f"{len(num_cells) + 1} weight_decays for num_cells={num_cells}."
                )
            weight_decays = MBPO_WEIGHT_DECAYS
        if len(weight_decays) != len(num_cells) + 1 or min(weight_decays) < 0:
            raise ValueError(
                f"weight_decays needs one non-negative value per layer ({len(num_cells) + 1}: the "
                f"hidden layers and the output layer), got {tuple(weight_decays)}."
            )
        if not min_log_var < max_log_var:
            raise ValueError(
                f"min_log_var ({min_log_var}) must be below max_log_var ({max_log_var})."
            )
        self.observation_dim, self.action_dim = observation_dim, action_dim
        self.num_members, self.num_elites, self.num_cells = num_members, num_elites, num_cells
        self.observation_key, self.action_key = observation_key, action_key
        self.next_observation_key, self.reward_key = next_observation_key, reward_key
        self.condition_dim, self.target_dim = observation_dim + action_dim, observation_dim + 1
        self.in_keys = [observation_key, action_key, next_observation_key, reward_key]

        widths = [self.condition_dim, *num_cells, 2 * self.target_dim]
        self.weights = nn.ParameterList(
            nn.Parameter(torch.empty(num_members, fan_in, fan_out))
            for fan_in, fan_out in zip(widths[:-1], widths[1:])
        )
        self.biases = nn.ParameterList(
            nn.Parameter(torch.zeros(num_members, 1, fan_out)) for fan_out in widths[1:]
        )
        self.activation = activation_class()
        self.register_buffer("weight_decays", torch.tensor([float(c) for c in weight_decays]))
        max_lv = torch.full((self.target_dim,), float(max_log_var))
        min_lv = torch.full((self.target_dim,), float(min_log_var))
        if learn_bounds:
            self.max_log_var, self.min_log_var = nn.Parameter(max_lv), nn.Parameter(min_lv)
        else:
            self.register_buffer("max_log_var", max_lv)
            self.register_buffer("min_log_var", min_lv)
        self.condition_normalizer = Normalizer(self.condition_dim)
        self.target_normalizer = Normalizer(self.target_dim, enabled=normalize_targets)
        self.register_buffer("elites", torch.arange(num_elites))
        self.rollout_mode = rollout_mode
        #: The generator of the member draws and samples of :meth:`predict` (``None``: torch's
        #: global one); :meth:`LearnedModelEnv.set_seed` sets it.
        self.generator: torch.Generator | None = None
        self.reset_parameters()
        # Kept out of the module tree (as the CVAE's paths): the state dict lists each tensor once.
        self.__dict__["_step_module"] = TensorDictModule(
            _EnsembleStep(self),
            in_keys=[observation_key, action_key],
            out_keys=[PREDICTED_OBSERVATION, PREDICTED_REWARD, PREDICTED_TARGET, PREDICTED_MEMBER],
        )

    # ---------------------------------------------------------------------------- configuration
    @property
    def rollout_mode(self) -> str:
        """``"sampled"`` (compute only each row's drawn member) or ``"all"`` (compute all, pick)."""
        return self._rollout_mode

    @rollout_mode.setter
    def rollout_mode(self, mode: str) -> None:
        if mode not in ROLLOUT_MODES:
            raise ValueError(f"rollout_mode must be one of {ROLLOUT_MODES}, got {mode!r}.")
        self._rollout_mode = mode

    @property
    def step_module(self) -> TensorDictModule:
        """Imagination path: (s, a) -> one random elite -> (s + Δs, r) under ``"prediction"``."""
        return self._step_module

    @torch.no_grad()
    def reset_parameters(self) -> None:
        """Truncated-normal weights (std ``1 / (2 √fan_in)``, cut at 2 std), zero biases (MBPO)."""
        for weight, bias in zip(self.weights, self.biases):
            std = 1.0 / (2.0 * math.sqrt(weight.shape[1]))
            nn.init.trunc_normal_(weight, std=std, a=-2.0 * std, b=2.0 * std)
            bias.zero_()

    @torch.no_grad()
    def set_elites(self, indices: Sequence[int] | torch.Tensor) -> None:
        """Set the ``num_elites`` distinct members used in rollouts (the trainer's choice)."""
        indices = torch.as_tensor(indices, dtype=torch.long).reshape(-1).cpu()
        if (
            indices.numel() != self.num_elites
            or indices.unique().numel() != indices.numel()
            or indices.min() < 0
            or indices.max() >= self.num_members
        ):
            raise ValueError(
                f"elites must be {self.num_elites} distinct member indices in [0, "
                f"{self.num_members}), got {indices.tolist()}."
            )
        self.elites.copy_(indices.to(self.elites.device))

    def fit_normalizers(self, tensordict: TensorDictBase) -> None:
        """Refit both normalisers on a batch of real transitions (MBPO: before every round)."""
        obs = tensordict.get(self.observation_key)
        self.condition_normalizer.fit(self.raw_condition(obs, tensordict.get(self.action_key)))
        self.target_normalizer.fit(
            self.raw_target(
                obs, tensordict.get(self.next_observation_key), tensordict.get(self.reward_key)
            )
        )

    # ------------------------------------------------------------------------------- layouts
    @staticmethod
    def raw_condition(observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``[s, a]`` before standardisation."""
        return torch.cat([observation, action], dim=-1)

    @staticmethod
    def raw_target(
        observation: torch.Tensor, next_observation: torch.Tensor, reward: torch.Tensor
    ) -> torch.Tensor:
        """``x = [Δs, r]`` before standardisation."""
        return torch.cat([next_observation - observation, reward], dim=-1)

    def condition(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Standardised ``[s, a]``."""
        return self.condition_normalizer(self.raw_condition(observation, action))

    def target(
        self, observation: torch.Tensor, next_observation: torch.Tensor, reward: torch.Tensor
    ) -> torch.Tensor:
        """Standardised ``x = [Δs, r]``."""
        return self.target_normalizer(self.raw_target(observation, next_observation, reward))

    # ------------------------------------------------------------------------------- networks
    def _hidden(self, x: torch.Tensor, members: torch.Tensor | None) -> torch.Tensor:
        # x [K, M, in] -> last hidden features [K, M, H]; members: which K members (None: all E).
        for weight, bias in zip(self.weights[:-1], self.biases[:-1]):
            if members is not None:
                weight, bias = weight[members], bias[members]
            x = self.activation(torch.baddbmm(bias, x, weight))
        return x

    def _head(
        self, h: torch.Tensor, members: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        weight, bias = self.weights[-1], self.biases[-1]
        if members is not None:
            weight, bias = weight[members], bias[members]
        # float32 from here on: under bf16 autocast only the matmuls run in bfloat16
        loc, raw_log_var = torch.baddbmm(bias, h, weight).float().chunk(2, dim=-1)
        return loc, soft_clamp_log_var(raw_log_var, self.min_log_var, self.max_log_var)

    def _per_member(self, condition: torch.Tensor) -> tuple[torch.Tensor, torch.Size]:
        # [E, *batch, in] or [*batch, in] (shared by all members) -> [E, N, in], batch.
        if condition.shape[-1] != self.condition_dim:
            raise ValueError(
                "GaussianEnsemble expects a condition of shape "
                f"[E, *batch, {self.condition_dim}] or [*batch, {self.condition_dim}], "
                f"got {list(condition.shape)}."
            )
        if condition.ndim >= 3 and condition.shape[0] == self.num_members:
            batch = condition.shape[1:-1]
            return condition.reshape(self.num_members, -1, self.condition_dim), batch
        batch = condition.shape[:-1]
        flat = condition.reshape(1, -1, self.condition_dim)
        return flat.expand(self.num_members, -1, -1), batch

    def forward(self, condition: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Every member's ``(loc, log_var)`` of the standardised target: ``[E, *batch, d]`` each.

        ``condition`` is the standardised ``[s, a]`` (:meth:`condition`): ``[E, *batch, in]`` gives
        each member its own rows (bootstrap training), ``[*batch, in]`` the same rows to all. (A
        shared batch whose first dim happens to equal E needs an explicit ``expand``.)
        """
        x, batch = self._per_member(condition)
        loc, log_var = self._head(self._hidden(x, None), None)
        shape = (self.num_members, *batch, self.target_dim)
        return loc.reshape(shape), log_var.reshape(shape)

    def features(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Last-hidden-layer features of every member, ``[E, *batch, H]`` (AMPO's feature map)."""
        x, batch = self._per_member(self.condition(observation, action))
        return self._hidden(x, None).reshape(self.num_members, *batch, self.num_cells[-1])

    # ------------------------------------------------- what other parts ask of a world model
    #: :class:`~torchrl_cvae.modules.protocols.UncertaintyModel`: the signals of
    #: :func:`~torchrl_cvae.evaluation.ensemble_uncertainty`; the gate's default is MACURA's.
    uncertainty_signals = ("disagreement", "gjs", "aleatoric_variance")
    default_gate_signal = "gjs"
    #: :class:`~torchrl_cvae.modules.protocols.AdaptableWorldModel`: AMPO's root of Σ_members MMD².
    mmd_root = True

    def uncertainty(
        self,
        observation: torch.Tensor,
        action: torch.Tensor,
        *,
        num_draws: int = 8,
        signals: Sequence[str] | None = None,
    ) -> TensorDictBase:
        """:func:`~torchrl_cvae.evaluation.ensemble_uncertainty` (all signals; no draws)."""
        from torchrl_cvae.evaluation.uncertainty import ensemble_uncertainty

        return ensemble_uncertainty(self, observation, action)

    def adaptation_features(
        self,
        real: TensorDictBase,
        simulated: TensorDictBase,
        *,
        feature: str = "mean",
        update: str = "prior",
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """AMPO's features: each member's last hidden layer, ``[E, N, H]``, for real and for
        simulated ``(s, a)``; ``feature`` and ``update`` are the CVAE's options, unused here."""
        obs, act = self.observation_key, self.action_key
        return tuple(  # type: ignore[return-value]  (float32: the kernel's distances)
            self.features(td.get(obs), td.get(act)).flatten(1, -2).float()
            for td in (real, simulated)
        )

    def adaptation_parameters(self, update: str = "prior") -> list[nn.Parameter]:
        """The hidden layers of every member (AMPO adapts the feature map, not the heads)."""
        return [*self.weights[:-1], *self.biases[:-1]]

    def bound_penalty(self) -> torch.Tensor:
        """``sum(max_log_var) - sum(min_log_var)`` of the shared log-variance bounds."""
        return log_var_bound_penalty(self.min_log_var, self.max_log_var)

    def weight_decay_loss(self) -> torch.Tensor:
        """MBPO's L2 term ``Σ_l c_l · ½ Σ W_l²``, summed over members (biases are not decayed)."""
        return sum(
            c * 0.5 * w.pow(2).sum() for c, w in zip(self.weight_decays.unbind(0), self.weights)
        )

    # ------------------------------------------------------------------------------ imagination
    def predict(
        self, observation: torch.Tensor, action: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """One imagined step: ``(s + Δs, r, x, member)`` with one random elite per row.

        Shapes: ``observation [*batch, obs_dim]``, ``action [*batch, act_dim]`` -> next
        observation ``[*batch, obs_dim]``, reward ``[*batch, 1]``, standardised x
        ``[*batch, target_dim]`` and the member index ``[*batch]`` (long).
        """
        batch = observation.shape[:-1]
        cond = self.condition(observation, action).reshape(-1, self.condition_dim)
        num_rows = cond.shape[0]
        slot = torch.randint(
            self.num_elites, (num_rows,), device=cond.device, generator=self.generator
        )
        member = self.elites[slot]
        if self.rollout_mode == "all":
            loc_all, log_var_all = self._head(
                self._hidden(cond.expand(self.num_members, -1, -1), None), None
            )
            rows = torch.arange(num_rows, device=cond.device)
            loc, log_var = loc_all[member, rows], log_var_all[member, rows]
        else:
            loc, log_var = self._drawn_members_only(cond, slot)
        if sampling_is_random():
            x = loc + torch.exp(0.5 * log_var) * normal_noise(loc, self.generator)
        else:
            x = loc
        real = self.target_normalizer.denormalize(x).reshape(*batch, self.target_dim)
        return (
            observation + real[..., :-1],
            real[..., -1:],
            x.reshape(*batch, self.target_dim),
            member.reshape(batch),
        )

    def _drawn_members_only(
        self, cond: torch.Tensor, slot: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        # Group rows by elite slot: row i goes to row position_i of block slot_i of a padded
        # [num_elites, max_count, in] block (position_i: how many earlier rows share its slot);
        # one batched pass over the elites' weights, then each row reads its own output back.
        num_rows = cond.shape[0]
        one_hot = F.one_hot(slot, self.num_elites)
        position = (one_hot.cumsum(0) - 1).gather(1, slot[:, None]).squeeze(1)
        max_count = int(one_hot.sum(0).max()) if num_rows else 0
        flat = slot * max_count + position  # each row's place in the packed block
        packed = cond.new_zeros(self.num_elites * max_count, self.condition_dim)
        packed.index_copy_(0, flat, cond)
        packed = packed.view(self.num_elites, max_count, self.condition_dim)
        loc_p, log_var_p = self._head(self._hidden(packed, self.elites), self.elites)
        return (
            loc_p.reshape(-1, self.target_dim).index_select(0, flat),
            log_var_p.reshape(-1, self.target_dim).index_select(0, flat),
        )

    def extra_repr(self) -> str:
        return (
            f"observation_dim={self.observation_dim}, action_dim={self.action_dim}, "
            f"num_members={self.num_members}, num_elites={self.num_elites}, "
            f"num_cells={self.num_cells}, rollout_mode={self.rollout_mode!r}"
        )
