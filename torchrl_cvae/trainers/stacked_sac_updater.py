"""S seeds' SAC updates as one batched computation over a leading seed dim."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase

from torchrl_cvae.objectives.functional import (
    sac_actor_loss,
    sac_alpha_loss,
    sac_critic_loss,
    sac_td0_target,
)
from torchrl_cvae.trainers.compiled_call import CompiledCall
from torchrl_cvae.trainers.sac_updater import SACUpdater, _stacked_mlp_plan
from torchrl_cvae.trainers.stacked_adam import StackedAdam
from torchrl_cvae.trainers.stacked_checks import ADAM_KEYS, check_stackable, drop_loss_cache
from torchrl_cvae.trainers.stacked_networks import (
    actor_head_layers,
    rsample_with_noise,
    stacked_actor_head,
    stacked_critics,
)

__all__ = ["StackedSACUpdater"]

def _cloned(value: Any) -> Any:
    """``value`` with every tensor cloned: views of the stacked storage would make
    ``torch.save`` write every seed's tensors into each seed's file."""
    if isinstance(value, torch.Tensor):
        return value.detach().clone()
    if isinstance(value, dict):
        return {k: _cloned(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_cloned(v) for v in value)
    return value


class StackedSACUpdater:
    """S :class:`~torchrl_cvae.trainers.SACUpdater` s updated as one batched computation.

    Soft Actor-Critic (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications",
    arXiv:1812.05905) with seeds as a batch dim, as PureJaxRL (C. Lu et al.,
    github.com/luchris429/purejaxrl; "Discovered Policy Optimisation", NeurIPS 2022) vmaps whole
    training runs over seeds: per seed the semantics of ``SACUpdater``
    (SAC v2, twin critics with delayed targets, TD(0), a learned temperature, the non-finite
    guard, Polyak), computed for all seeds with one ``baddbmm`` per layer.

    Design. Every parameter of every seed (actor, critics, critic targets, ``log_alpha``) is
    copied once into an ``[S, ...]`` leaf, and the seed's own tensor is pointed at its row
    (``p.data = stacked[i]``): the seeds' actors (collection, evaluation) and state dicts see the
    live values with no copy per update, and the batched MLPs read the leaves directly. The loss
    is the functional SAC of :mod:`torchrl_cvae.objectives.functional` with the action noise
    given explicitly, drawn per seed in ``SACLoss``' order (next-state actions, then the policy's
    actions) inside the seed's random-stream context, so that seed ``i`` consumes its stream as a
    run of its own does. The optimiser is :class:`~torchrl_cvae.trainers.stacked_adam.StackedAdam`
    (torch's Adam kernel on the stepped seeds' rows, a step count per seed). Seed losses share no
    tensor, so seed ``i``'s gradient wrt seed ``j``'s parameters is exactly zero. Why not
    ``torch.func.vmap`` over ``functional_call``: it costs Python time per call and compiles less
    cleanly (``FusedCriticSACLoss``' notes); ``baddbmm`` over stacked weights is its fused-critic
    plan with one more batch dim. Why not copies into stacked tensors per update: they cost a
    pass over all weights each time, and the seeds' actors would lag behind.

    A seed that is inactive (``active[i]`` false) or whose loss or gradient is non-finite does not
    move: weights, targets, ``log_alpha``, Adam moments and step count. A skip is counted in that
    seed's ``SACUpdater.skipped_updates``/``consecutive_skips``. The updaters stay the home of the
    counters and (after :meth:`sync_to_updaters`) of the optimiser state; do not call their own
    ``update`` meanwhile.

    Args:
        updaters: S ``SACUpdater`` s of one architecture and one set of hyper-parameters.

    Keyword Args:
        contexts: per seed, a callable returning the context manager of its random stream (e.g.
            ``lane.rng.active``): seed ``i``'s noise is drawn inside ``contexts[i]()``. Default:
            drawn from the current global stream, seed after seed.
        compile: as ``SACUpdater``'s: ``True`` compiles the stacked loss (and its backward)
            with inductor, a dict gives :func:`torch.compile` kwargs; an eager fallback with one
            warning if compilation fails. The noise comes in as an input, so compiled and eager
            draw the same numbers. Default: ``False``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> from torchrl_cvae.modules import make_sac_actor, make_sac_qvalue
        >>> spec = Bounded(-1.0, 1.0, shape=(2,))
        >>> updaters = [SACUpdater(make_sac_actor(4, spec, num_cells=(16,)),
        ...                        make_sac_qvalue(4, 2, num_cells=(16,)), action_spec=spec)
        ...             for _ in range(3)]
        >>> stacked = StackedSACUpdater(updaters)
        >>> flags = torch.zeros(8, 1, dtype=torch.bool)
        >>> batches = [TensorDict(observation=torch.randn(8, 4), action=torch.rand(8, 2),
        ...     next=TensorDict(observation=torch.randn(8, 4), reward=torch.randn(8, 1),
        ...                     done=flags, terminated=flags, batch_size=[8]), batch_size=[8])
        ...     for _ in range(3)]
        >>> out = stacked.update(batches, active=[True, False, True])
        >>> sorted(out[0].keys()), out[1]
        (['alpha', 'entropy', 'loss_actor', 'loss_alpha', 'loss_qvalue', 'skipped'], None)
        >>> stacked.optimizer.steps(0).tolist()  # the inactive seed did not step
        [1.0, 0.0, 1.0]
        >>> states = stacked.state_dict()  # per seed, SACUpdater's format
        >>> updaters[2].load_state_dict(states[2])
    """

    metric_keys = SACUpdater.metric_keys

    def __init__(
        self,
        updaters: Sequence[SACUpdater],
        *,
        contexts: Sequence[Callable[[], contextlib.AbstractContextManager]] | None = None,
        compile: bool | dict[str, Any] = False,
    ) -> None:
        self.updaters = list(updaters)
        check_stackable(self.updaters)
        self.num_seeds = len(self.updaters)
        if contexts is not None and len(contexts) != self.num_seeds:
            raise ValueError(f"got {len(contexts)} contexts for {self.num_seeds} updaters.")
        self.contexts = list(contexts) if contexts is not None else None
        loss = self.updaters[0].loss_module
        self.gamma = float(loss.value_estimator.gamma)
        self.tau = self.updaters[0].tau
        self.loss_function = loss.loss_function
        self._actor_module = loss.actor_network  # builds the distribution from (loc, scale)
        self._actor_layers = actor_head_layers(loss.actor_network)
        self._critic_in_keys, _, self._critic_layers = _stacked_mlp_plan(loss.qvalue_network)
        self._target_entropy = torch.stack(
            [u.loss_module.target_entropy.detach().float() for u in self.updaters])
        self._stack_parameters()
        last = [layer for layer in self._actor_layers if isinstance(layer, tuple)][-1]
        self.action_dim = self.actor_params[(*last, "weight")].shape[1] // 2  # loc and scale
        hyper = self._adam_hyper_parameters()
        self.optimizer = StackedAdam(
            [{**h, "params": params} for h, params in zip(hyper, self._groups)], self.num_seeds)
        self._gather_optimizer_state()
        self._loss_step = CompiledCall(self._losses, compile=compile, what="the stacked SAC loss",
                                       fallback="the stacked SAC updates run eagerly")

    @property
    def compiled(self) -> bool:
        """Whether the loss runs compiled (``False`` after falling back to eager)."""
        return self._loss_step.compiled

    # -- construction --------------------------------------------------------------------------

    def _adam_hyper_parameters(self) -> list[dict[str, Any]]:
        hyper = [{k: g.get(k) for k in ADAM_KEYS if k in g}
                 for g in self.updaters[0].optimizer.param_groups]
        for u in self.updaters[1:]:
            if [{k: g.get(k) for k in h} for h, g in zip(hyper, u.optimizer.param_groups)] != hyper:
                raise ValueError("the SACUpdaters' Adam hyper-parameters differ.")
        return hyper

    def _stack_parameters(self) -> None:
        """Copy each seed's tensors into ``[S, ...]`` leaves and point the seed's tensors at
        their rows (``.data``: the seeds' modules and optimisers keep their own objects)."""
        losses = [u.loss_module for u in self.updaters]

        def stack(tensors: list[torch.Tensor], grad: bool) -> torch.Tensor:
            stacked = torch.stack([t.detach() for t in tensors]).requires_grad_(grad)
            for i, t in enumerate(tensors):
                t.data = stacked.detach()[i]
            return stacked

        keys = [k for k, _ in losses[0].actor_network_params.items(True, True)]
        self.actor_params = {k: stack([l.actor_network_params.get(k) for l in losses], True)
                             for k in keys}
        keys = [k for k, _ in losses[0].qvalue_network_params.items(True, True)]
        self.critic_params = {k: stack([l.qvalue_network_params.get(k) for l in losses], True)
                              for k in keys}
        self.target_params = {k: stack([l.target_qvalue_network_params.get(k) for l in losses],
                                       False) for k in keys}
        self.log_alpha = stack([l.log_alpha for l in losses], True)
        # the optimiser groups of SACUpdater, in its order: actor, critics, log_alpha
        self._groups = [list(self.actor_params.values()), list(self.critic_params.values()),
                        [self.log_alpha]]
        for u, loss in zip(self.updaters, losses):
            # GuardedUpdater's Polyak lists are .data aliases taken at its construction: renew
            # them (and torchrl's cached aliases) so the updater's own view stays the live one
            u._online = [p.data for p in loss.qvalue_network_params.values(True, True)]
            u._target = [loss.target_qvalue_network_params.get(k).data for k in keys]
            drop_loss_cache(loss)

    def _gather_optimizer_state(self, seeds: Sequence[int] | None = None) -> None:
        """Each seed's Adam moments and step counts into the stacked optimiser."""
        for i in range(self.num_seeds) if seeds is None else seeds:
            u = self.updaters[i]
            for g, group in enumerate(u.optimizer.param_groups):
                state = self.optimizer.state[g]
                for k, p in enumerate(group["params"]):
                    own = u.optimizer.state.get(p, {})
                    state["exp_avg"][k][i] = own["exp_avg"] if own else 0.0
                    state["exp_avg_sq"][k][i] = own["exp_avg_sq"] if own else 0.0
                    state["step"][k][i] = own["step"] if own else 0.0

    # -- the update ----------------------------------------------------------------------------

    def draw_noise(self, batch_size: int) -> torch.Tensor:
        """``[2, batch_size, action_dim]`` standard normals from the current global stream,
        drawn as ``SACLoss`` draws them: the next-state actions' first, then the policy's."""
        param = self.log_alpha
        return torch.stack([torch.empty(batch_size, self.action_dim, dtype=torch.float32,
                                        device=param.device).normal_() for _ in range(2)])

    def _policy(self, obs: torch.Tensor, params: dict) -> torch.distributions.Distribution:
        loc, scale = stacked_actor_head(self._actor_layers, params, obs)
        params_td = TensorDict(loc=loc, scale=scale, batch_size=loc.shape[:-1])
        return self._actor_module.build_dist_from_params(params_td)

    @staticmethod
    def _batch_size(batches: Sequence[TensorDictBase]) -> int:
        sizes = {tuple(b.batch_size) for b in batches}
        if len(sizes) != 1 or len(next(iter(sizes))) != 1:
            raise ValueError(f"the batches must share one 1-D batch size, got {sorted(sizes)}.")
        return next(iter(sizes))[0]

    def _stack_batches(self, batches: Sequence[TensorDictBase]) -> dict[str, torch.Tensor]:
        self._batch_size(batches)

        def get(key: Any) -> torch.Tensor:
            return torch.stack([b.get(key) for b in batches])

        return {"observation": get("observation"), "action": get("action"),
                "next_observation": get(("next", "observation")),
                "reward": get(("next", "reward")).squeeze(-1),
                "terminated": get(("next", "terminated")).squeeze(-1)}

    def losses(self, batches: Sequence[TensorDictBase], noise: torch.Tensor) -> TensorDict:
        """Every seed's SAC losses (with their graph) on its batch and its ``noise [S, 2, B, A]``.

        Returns a ``[S]`` TensorDict: ``loss_actor``, ``loss_qvalue``, ``loss_alpha`` (each
        seed's mean over its batch), ``alpha``, ``entropy`` and ``td_error [S, B]``.
        """
        names = ("loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy", "td_error")
        out = self._loss_step(self._stack_batches(batches), noise)
        return TensorDict(dict(zip(names, out)), batch_size=[self.num_seeds])

    def _losses(self, data: dict[str, torch.Tensor], noise: torch.Tensor) -> tuple:
        # tensors in, tensors out: what torch.compile traces (the batches are stacked before)
        obs, next_obs = data["observation"], data["next_observation"]
        alpha = self.log_alpha.detach().exp()
        with torch.no_grad():
            next_dist = self._policy(next_obs, self.actor_params)
            next_action, next_log_prob = rsample_with_noise(next_dist, noise[:, 0])
            next_q = stacked_critics(self._critic_in_keys, self._critic_layers,
                                     self.target_params,
                                     {"observation": next_obs, "action": next_action})
            target = sac_td0_target(data["reward"], data["terminated"], next_q, next_log_prob,
                                    alpha, self.gamma)
        q = stacked_critics(self._critic_in_keys, self._critic_layers, self.critic_params,
                            {"observation": obs, "action": data["action"]})
        loss_qvalue, td_error = sac_critic_loss(q, target, self.loss_function)
        action, log_prob = rsample_with_noise(self._policy(obs, self.actor_params), noise[:, 1])
        detached = {k: v.detach() for k, v in self.critic_params.items()}
        q_pi = stacked_critics(self._critic_in_keys, self._critic_layers, detached,
                               {"observation": obs, "action": action})
        loss_alpha = sac_alpha_loss(self.log_alpha, log_prob.detach(), self._target_entropy)
        return (sac_actor_loss(q_pi, log_prob, alpha), loss_qvalue, loss_alpha, alpha,
                -log_prob.detach().mean(-1), td_error)

    def _noise(self, batch_size: int, active: list[bool]) -> torch.Tensor:
        draws = []
        for i, on in enumerate(active):
            if not on:  # an inactive seed draws nothing, as a run that does not update
                draws.append(torch.zeros(2, batch_size, self.action_dim,
                                         device=self.log_alpha.device))
                continue
            with self.contexts[i]() if self.contexts else contextlib.nullcontext():
                draws.append(self.draw_noise(batch_size))
        return torch.stack(draws)

    def update(
        self,
        batches: Sequence[TensorDictBase | None],
        active: Sequence[bool] | None = None,
        *,
        noise: torch.Tensor | None = None,
    ) -> list[TensorDictBase | None]:
        """One guarded SAC step of every active seed, then its Polyak update.

        Args:
            batches: per seed, transitions as ``SACUpdater.update`` takes them (one batch size);
                ``None`` for an inactive seed. Each active seed's ``td_error`` is written into
                its batch, as ``SACUpdater`` does.
            active: per seed, whether it updates. Default: all.

        Keyword Args:
            noise: ``[S, 2, B, action_dim]`` standard normals (next-state actions, then the
                policy's); default: drawn per active seed (see ``contexts``).

        Returns:
            Per seed, ``SACUpdater.update``'s metrics (``skipped`` 1 when the seed's step was
            skipped as non-finite); ``None`` for an inactive seed.
        """
        s = self.num_seeds
        active = [True] * s if active is None else [bool(a) for a in active]
        if len(batches) != s or len(active) != s:
            raise ValueError(f"got {len(batches)} batches and {len(active)} active flags for "
                             f"{s} seeds.")
        if any(on and b is None for on, b in zip(active, batches)):
            raise ValueError("an active seed has no batch.")
        if not any(active):
            return [None] * s
        filler = next(b for on, b in zip(active, batches) if on)  # computed, never stepped
        batches = [b if on else filler for on, b in zip(active, batches)]
        batch_size = self._batch_size(batches)
        if noise is None:
            noise = self._noise(batch_size, active)
        elif noise.shape != (s, 2, batch_size, self.action_dim):
            raise ValueError(f"noise must have shape {[s, 2, batch_size, self.action_dim]}, got "
                             f"{list(noise.shape)}.")
        out = self.losses(batches, noise)
        total = out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]
        self.optimizer.zero_grad()
        total.sum().backward()
        grads = [p.grad for group in self._groups for p in group if p.grad is not None]
        norms = torch.stack([torch.linalg.vector_norm(g.reshape(s, -1), dim=1) for g in grads])
        finite = total.detach().isfinite() & norms.isfinite().all(0)
        step = finite & torch.tensor(active, device=finite.device)
        self.optimizer.step(step)
        self.optimizer.zero_grad()
        stepped = step.tolist()
        self._polyak(step, all(stepped))
        metrics = out.select(*self.metric_keys).detach()
        results: list[TensorDictBase | None] = []
        for i, (u, on, ok) in enumerate(zip(self.updaters, active, stepped)):
            if not on:
                results.append(None)
                continue
            batches[i].set(u.loss_module.tensor_keys.priority, out["td_error"][i])
            u.consecutive_skips = 0 if ok else u.consecutive_skips + 1
            u.skipped_updates += 0 if ok else 1
            seed_metrics = metrics[i].clone()
            seed_metrics.set("skipped", torch.tensor(0 if ok else 1))
            results.append(seed_metrics)
        return results

    @torch.no_grad()
    def _polyak(self, step: torch.Tensor, all_stepped: bool) -> None:
        """``target <- target + tau (online - target)`` for the stepped seeds only."""
        for key, target in self.target_params.items():
            online = self.critic_params[key].detach()
            if all_stepped:
                target.lerp_(online, self.tau)
            else:  # where: exact for the others, whatever their values
                mask = step.view(-1, *[1] * (target.ndim - 1))
                target.copy_(torch.where(mask, target.lerp(online, self.tau), target))

    # -- state ---------------------------------------------------------------------------------

    def sync_to_updaters(self, seeds: Sequence[int] | None = None) -> None:
        """Write the stacked Adam state (moments and step counts) into each seed's (or the
        ``seeds``') ``SACUpdater.optimizer``, in torch's own format. Weights, targets and
        counters are always live in the updaters; only the optimiser state needs this."""
        for i in range(self.num_seeds) if seeds is None else seeds:
            u = self.updaters[i]
            for g, group in enumerate(u.optimizer.param_groups):
                state = self.optimizer.state[g]
                for k, p in enumerate(group["params"]):
                    step = state["step"][k][i]
                    if float(step) == 0:
                        u.optimizer.state.pop(p, None)
                        continue
                    u.optimizer.state[p] = {"step": step.clone(),
                                            "exp_avg": state["exp_avg"][k][i].clone(),
                                            "exp_avg_sq": state["exp_avg_sq"][k][i].clone()}

    def state_dict(self) -> list[dict[str, Any]]:
        """Per seed, ``SACUpdater.state_dict()`` (a single run loads it), with tensors of
        their own (copies, not views of the stacked storage)."""
        self.sync_to_updaters()
        return [_cloned(u.state_dict()) for u in self.updaters]

    def seed_state_dict(self, seed: int) -> dict[str, Any]:
        """``state_dict()[seed]``, without copying the other seeds' state."""
        self.sync_to_updaters([seed])
        return _cloned(self.updaters[seed].state_dict())

    def load_seed_state_dict(self, seed: int, state_dict: dict[str, Any]) -> None:
        """Load one seed's state (a single run's ``SACUpdater.state_dict()`` too)."""
        self.updaters[seed].load_state_dict(state_dict)  # in place, into the stacked rows
        self._adam_hyper_parameters()  # the seeds' Adam settings must still agree
        self._gather_optimizer_state([seed])

    def load_state_dict(self, state_dicts: Sequence[dict[str, Any]]) -> None:
        """Load per seed what :meth:`state_dict` (or a single ``SACUpdater``) returned."""
        if len(state_dicts) != self.num_seeds:
            raise ValueError(f"got {len(state_dicts)} state dicts for {self.num_seeds} seeds.")
        for u, state in zip(self.updaters, state_dicts):
            u.load_state_dict(state)  # copies in place, into the rows of the stacked leaves
        for group, hyper in zip(self.optimizer.param_groups, self._adam_hyper_parameters()):
            group.update(hyper)
        self._gather_optimizer_state()
