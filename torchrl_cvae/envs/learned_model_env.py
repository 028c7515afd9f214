"""A TorchRL env that steps a learned one-step model: the shared base of the world-model envs."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Categorical, Composite, TensorSpec, Unbounded
from torchrl.envs import EnvBase
from torchrl.envs.model_based import ModelBasedEnvBase

from torchrl_cvae._keys import PREDICTED_OBSERVATION, PREDICTED_REWARD
from torchrl_cvae._utils import check_tensor
from torchrl_cvae.envs.start_states import StartStates, StartStateSource
from torchrl_cvae.envs.termination import TerminationFn, no_termination


class LearnedModelEnv(ModelBasedEnvBase):
    """Roll out TorchRL policies in a learned model of ``(s, a) -> (s', r)``.

    ``world_model`` is any module with a ``step_module`` that reads ``observation`` and ``action``
    and writes ``("prediction", "observation")`` (s') and ``("prediction", "reward")``; the CVAE is
    one (:class:`~torchrl_cvae.CVAEWorldModel`), a probabilistic ensemble can be another. Termination
    comes from a known function of the transition, as in MBPO, never from the model.

    **Start states.** A world model starts where real data was. Explicit states win:
    ``env.reset(td, set_state=True)`` or ``env.rollout(H, policy, tensordict=td, set_state=True)``
    with ``td["observation"]`` of shape ``[*batch, obs_dim]`` (a replay-buffer sample, say), any
    batch size (an empty one raises a ``ValueError``). Any reset without states draws them from
    the env's *start-state source* (``start_states=`` at construction, or
    :meth:`set_start_states`): a tensor ``[N, obs_dim]`` of real observations, a TensorDict, or a
    replay buffer, read as it is at each draw. That covers a collector's resets
    (``Collector(world_model, policy, ...)``), the partial reset of a branch that terminates
    during ``rollout(..., break_when_any_done=False)`` (only that branch restarts; the others
    continue, so every step is a valid model transition) and TorchRL's planners. Without a
    source, the states of the last explicit reset serve as one; with neither, the error says how
    to give one. The env declares ``set_state`` support, the form TorchRL 0.15 requires for
    states passed to ``reset``.

    **Seeding.** :meth:`set_seed` seeds a ``torch.Generator`` that the env owns and hands to the
    world model: every draw of a rollout (latent samples, the ensemble's member, start states)
    comes from it, so two rollouts after the same ``set_seed`` are identical whatever the global
    RNG does. Before any ``set_seed``, draws come from torch's global generator
    (``torch.manual_seed`` makes them reproducible).

    Transforms compose: ``TransformedEnv(env, t)`` works with ``StepCounter`` (whose truncated
    branches restart from the pool too), ``ObservationNorm``, ``DoubleToFloat``, ``RewardSum``,
    ``InitTracker`` and the like. The observation is also the env's ``state_spec``: that is how a
    ``TransformedEnv`` hands the caller's start states on to this env's reset. They arrive as given
    (TorchRL inverts neither ``ObservationNorm`` nor ``DoubleToFloat`` on reset inputs), so start
    states are in the world model's own space: raw, and in its dtype. Beware that:

    * the world model reads each step's ``observation`` from the step's input, so a transform that
      rewrites it must undo it on the way in (``ObservationNorm(..., in_keys_inv=["observation"])``;
      ``DoubleToFloat`` does by itself) or write a new key (``out_keys=["observation_norm"]``, which
      keeps the rollout's ``"observation"`` raw, hence reusable as start states);
    * start states sliced from a rollout (``rollout[..., -1]``, ``rollout[:, 0]``) can be passed as
      they are, but under a transform one that keeps the rollout's ``"time"`` dim must be renamed
      first (``td.rename(*[None] * td.batch_dims)``): a ``TransformedEnv`` rolls out by itself, and
      only this env's own :meth:`rollout` drops the names;
    * in TorchRL 0.14 ``RewardSum`` and ``InitTracker`` size their entries from the env's
      ``batch_size``: behind them, build the env with ``batch_size=[B]``, B the start batch.

    Inputs are checked (key, shape, dtype, finiteness; the action's dtype must be the action spec's)
    and wrong ones raise with the expected and the actual value; ``validate_inputs=False`` skips the
    per-step checks on hot paths (the start states given to reset, once per rollout, and the output
    of ``termination_fn`` are always checked).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded, Unbounded
        >>> from torchrl.envs import StepCounter, TransformedEnv
        >>> from torchrl_cvae import CVAE, CVAEWorldModel
        >>> cvae = CVAE(3, 2, encoder_cells=(16,), prior_cells=(16,), decoder_cells=(16,))
        >>> model_env = CVAEWorldModel(cvae, observation_spec=Unbounded(shape=(3,)),
        ...                            action_spec=Bounded(-1.0, 1.0, shape=(2,)))
        >>> env = TransformedEnv(model_env, StepCounter(max_steps=3))
        >>> start = TensorDict(observation=torch.zeros(8, 3), batch_size=[8])
        >>> rollout = env.rollout(7, tensordict=start, break_when_any_done=False, set_state=True)
        >>> rollout["next", "truncated"][0].squeeze(-1)
        tensor([False, False,  True, False, False,  True, False])
        >>> rollout["step_count"][0].squeeze(-1)
        tensor([0, 1, 2, 0, 1, 2, 0])
        >>> bool((rollout["observation"][:, [3, 6]] == 0).all())  # restarted from the start states
        True
    """

    #: The world-model class a subclass wraps: checked by ``__init__``, built by :meth:`from_env`.
    model_class: type | None = None
    #: ``reset(td, set_state=True)`` starts from the states in ``td`` (TorchRL's set-state API).
    _supports_set_state = True

    def __init__(
        self,
        world_model: TensorDictModuleBase,
        *,
        observation_spec: TensorSpec,
        action_spec: TensorSpec,
        reward_spec: TensorSpec | None = None,
        termination_fn: TerminationFn | None = None,
        observation_key: str | None = None,
        action_key: str | None = None,
        device: torch.device | str | None = None,
        batch_size: Sequence[int] | torch.Size | None = None,
        validate_inputs: bool = True,
        start_states: StartStateSource | None = None,
    ) -> None:
        name = type(self).__name__
        # None: the model's own keys (a CVAE or an ensemble names them), else the defaults
        if observation_key is None:
            observation_key = getattr(world_model, "observation_key", "observation")
        if action_key is None:
            action_key = getattr(world_model, "action_key", "action")
        if self.model_class is not None and not isinstance(world_model, self.model_class):
            raise TypeError(
                f"{name} expects a {self.model_class.__name__}, got {type(world_model).__name__}."
            )
        if not hasattr(world_model, "step_module"):
            raise TypeError(
                f"world_model must expose a `step_module` (got {type(world_model).__name__})."
            )
        dims = (
            getattr(world_model, "observation_dim", None),
            getattr(world_model, "action_dim", None),
        )
        if None not in dims and (observation_spec.shape[-1:], action_spec.shape[-1:]) != (
            (dims[0],),
            (dims[1],),
        ):
            raise ValueError(
                f"specs (observation {list(observation_spec.shape)}, action "
                f"{list(action_spec.shape)}) do not match the {type(world_model).__name__} "
                f"(observation_dim={dims[0]}, action_dim={dims[1]})."
            )
        if device is None:
            param = next(iter(world_model.parameters()), None)
            device = param.device if param is not None else torch.device("cpu")
        # Imagined states can be terminal at once (a model error), hence allow_done_after_reset.
        super().__init__(
            world_model, device=device, batch_size=batch_size, allow_done_after_reset=True
        )
        batch = self.batch_size
        self._observation_key, self._action_key = observation_key, action_key
        self.termination_fn = no_termination if termination_fn is None else termination_fn
        self.validate_inputs = validate_inputs
        obs_spec = observation_spec.clone().to(self.device)
        if len(obs_spec.shape) != 1:
            raise ValueError(
                f"observation_spec must be 1-D [obs_dim], got shape {list(obs_spec.shape)}."
            )
        if reward_spec is None:
            reward_spec = Unbounded(shape=(1,), dtype=torch.float32)
        flag = Categorical(2, shape=(1,), dtype=torch.bool)
        self.observation_spec = Composite({observation_key: obs_spec}).expand(batch).clone()
        # The observation is also the env's state (its input besides the action), as in TorchRL's
        # stateless PendulumEnv: TransformedEnv forwards only reset and state keys to the base
        # env's _reset, so this is what lets start states through a transform.
        self.state_spec = self.observation_spec.clone()
        self.action_spec = (
            action_spec.clone().to(self.device).expand(*batch, *action_spec.shape).clone()
        )
        self.reward_spec = (
            reward_spec.clone().to(self.device).expand(*batch, *reward_spec.shape).clone()
        )
        self.done_spec = (
            Composite(done=flag, terminated=flag.clone(), truncated=flag.clone())
            .to(self.device)
            .expand(batch)
            .clone()
        )
        self.observation_dim = obs_spec.shape[-1]
        self.action_dim = action_spec.shape[-1]
        self._obs_dtype = obs_spec.dtype
        self._start_source: StartStates | None = None
        self._last_starts: StartStates | None = None  # the states of the last explicit reset
        self._generator: torch.Generator | None = None
        if start_states is not None:
            self.set_start_states(start_states)

    @classmethod
    def from_env(
        cls,
        env: EnvBase,
        *,
        termination_fn: TerminationFn | None = None,
        device: torch.device | str | None = None,
        batch_size: Sequence[int] | torch.Size | None = None,
        validate_inputs: bool = True,
        start_states: StartStateSource | None = None,
        **model_kwargs: Any,
    ) -> LearnedModelEnv:
        """Build a fresh :attr:`model_class` sized for ``env`` (its ``"observation"`` and action
        specs) and wrap it.

        ``model_kwargs`` go to the model (:class:`~torchrl_cvae.modules.CVAE`: ``latent_dim``,
        ``encoder_cells``, ...; :class:`~torchrl_cvae.modules.GaussianEnsemble`: ``num_members``,
        ``num_cells``, ...). The model works in float32: give the real env ``DoubleToFloat()`` so
        that its observations (the start states) are float32 too.
        """
        if cls.model_class is None:
            raise TypeError(f"{cls.__name__} has no model_class to build; construct it directly.")
        obs_spec = env.observation_spec_unbatched["observation"]
        act_spec = env.action_spec_unbatched
        if len(obs_spec.shape) != 1 or len(act_spec.shape) != 1:
            raise ValueError(
                f"from_env needs flat observation and action specs, got {list(obs_spec.shape)} and "
                f"{list(act_spec.shape)}."
            )
        model = cls.model_class(obs_spec.shape[-1], act_spec.shape[-1], **model_kwargs)
        return cls(
            model,
            observation_spec=Unbounded(shape=obs_spec.shape, dtype=torch.float32),
            action_spec=act_spec,
            termination_fn=termination_fn,
            device=device,
            batch_size=batch_size,
            validate_inputs=validate_inputs,
            start_states=start_states,
        )

    # ----------------------------------------------------------------------------- start states
    def set_start_states(self, source: StartStateSource | None) -> None:
        """Draw the states of resets that are given none from ``source``: a tensor
        ``[N, obs_dim]`` of real observations, or a TensorDict or replay buffer holding the
        observation key (``None``: no source)."""
        self._start_source = (
            None
            if source is None
            else StartStates(source, self._observation_key, self.observation_dim)
        )

    @property
    def start_states(self) -> StartStateSource | None:
        """The start-state source given to :meth:`set_start_states` (or ``start_states=``)."""
        return None if self._start_source is None else self._start_source.source

    def sample_start_states(self, batch_size: int) -> TensorDictBase:
        """``batch_size`` start states drawn from the source, as a TensorDict ``[batch_size]``."""
        obs = self._draw_start_states(torch.Size([batch_size]))
        return TensorDict({self._observation_key: obs}, batch_size=[batch_size], device=self.device)

    def _draw_start_states(self, batch: torch.Size) -> torch.Tensor:
        source = self._start_source if self._start_source is not None else self._last_starts
        if source is None:
            name = type(self).__name__
            raise ValueError(
                f"{name}.reset has no start states: give the env a source of real states "
                f"({name}(..., start_states=replay_buffer) or env.set_start_states(states), a "
                f"tensor [N, {self.observation_dim}] or a buffer holding "
                f"{self._observation_key!r}), or pass them: env.reset(td, set_state=True), "
                "env.rollout(H, policy, tensordict=td, set_state=True)."
            )
        obs = source.draw(batch.numel(), generator=self._generator, device=self.device)
        return obs.to(self._obs_dtype).reshape(*batch, self.observation_dim)

    def set_specs_from_env(self, env: EnvBase) -> None:
        """TorchRL's spec copy from ``env``, keeping the observation as the state (start
        states pass through a ``TransformedEnv`` in front as before)."""
        super().set_specs_from_env(env)
        self.state_spec = Composite(
            {self._observation_key: self.observation_spec[self._observation_key].clone()},
            shape=self.batch_size,
        )

    def rollout(self, max_steps: int, *args, tensordict: TensorDictBase | None = None, **kwargs):
        """:meth:`EnvBase.rollout`, accepting start states that carry dimension names.

        Start states are often sliced from an earlier rollout, whose batch dims are named
        ``"time"``; TorchRL would then fail on a duplicate ``"time"`` name, so names are dropped.
        A :class:`~torchrl.envs.TransformedEnv` around this env runs its own rollout, which never
        reaches this method: there, drop the names before the call (see the class docstring).
        """
        if tensordict is not None and any(name is not None for name in tensordict.names):
            # rename(None) only works for one batch dim; one None per dim works for any
            tensordict = tensordict.rename(*[None] * tensordict.batch_dims)
        return super().rollout(max_steps, *args, tensordict=tensordict, **kwargs)

    # ----------------------------------------------------------------------------------- reset
    def _reset(
        self,
        tensordict: TensorDictBase | None = None,
        set_state: bool | None = None,
        **kwargs,
    ) -> TensorDictBase:
        # set_state=True: the states in tensordict; False (a collector's or a rollout's partial
        # reset): drawn from the source; None (a TransformedEnv's reset): the given ones, if any.
        name = type(self).__name__
        has_obs = tensordict is not None and self._observation_key in tensordict.keys()
        if set_state and not has_obs:
            raise ValueError(
                f"{name}.reset(td, set_state=True) needs td[{self._observation_key!r}] of shape "
                f"[*batch, {self.observation_dim}]."
            )
        batch = tensordict.batch_size if tensordict is not None else self.batch_size
        if has_obs and set_state is not False:
            obs = check_tensor(
                tensordict,
                self._observation_key,
                last_dim=self.observation_dim,
                dtype=self._obs_dtype,
                where=f"{name}.reset",
                batch_shape=tensordict.batch_size,
                # an empty batch would leave partial resets nothing to restart from
                nonempty="start state",
            )
            obs = obs.to(self.device)
            starts = obs.detach().reshape(-1, self.observation_dim).clone()
            self._last_starts = StartStates(starts, self._observation_key, self.observation_dim)
        else:
            obs = self._draw_start_states(batch)
        false = torch.zeros(*batch, 1, dtype=torch.bool, device=self.device)
        return TensorDict(
            {
                self._observation_key: obs,
                "done": false,
                "terminated": false.clone(),
                "truncated": false.clone(),
            },
            batch_size=batch,
            device=self.device,
        )

    # ------------------------------------------------------------------------------------ step
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        if not self.validate_inputs:
            obs = tensordict.get(self._observation_key)
        else:
            where = f"{type(self).__name__}.step"
            obs = check_tensor(
                tensordict,
                self._observation_key,
                last_dim=self.observation_dim,
                dtype=self._obs_dtype,
                where=where,
            )
            check_tensor(
                tensordict,
                self._action_key,
                last_dim=self.action_dim,
                # an int action would be cast silently by the model, a float64 one fail inside it
                dtype=self.full_action_spec[self._action_key].dtype,
                where=where,
                batch_shape=obs.shape[:-1],
            )
        action = tensordict.get(self._action_key)
        batch = obs.shape[:-1]
        inputs = TensorDict(
            {self._observation_key: obs, self._action_key: action}, batch_size=batch
        )
        prediction = self.world_model.step_module(inputs)
        next_obs = prediction.get(PREDICTED_OBSERVATION)
        reward = prediction.get(PREDICTED_REWARD)
        terminated = self.termination_fn(obs, action, next_obs)
        # Checked even without validate_inputs: cheap, and a user function is the likely culprit.
        if not isinstance(terminated, torch.Tensor):
            raise TypeError(
                f"termination_fn {_name_of(self.termination_fn)!r} must return a bool tensor of "
                f"shape [*batch, 1] (here {[*batch, 1]}), got {type(terminated).__name__}."
            )
        terminated = terminated.to(torch.bool)
        if terminated.shape != (*batch, 1):
            raise ValueError(
                f"termination_fn {_name_of(self.termination_fn)!r} must return a bool tensor of "
                f"shape {[*batch, 1]}, got {list(terminated.shape)}."
            )
        return TensorDict(
            {
                self._observation_key: next_obs,
                "reward": reward,
                "terminated": terminated,
                "done": terminated.clone(),
                "truncated": torch.zeros_like(terminated),
            },
            batch_size=batch,
            device=self.device,
        )

    def _set_seed(self, seed: int | None) -> None:
        # The env's own generator, for every draw of its rollouts (world model and start states).
        if seed is None:
            self._generator = None
        else:
            self._generator = torch.Generator(device=self.device).manual_seed(int(seed))
        if not hasattr(self.world_model, "generator"):
            raise TypeError(
                f"{type(self.world_model).__name__} has no `generator` attribute: a seedable "
                "world model implements torchrl_cvae.modules.protocols.SeedableWorldModel."
            )
        self.world_model.generator = self._generator


def _name_of(fn: object) -> str:
    return getattr(fn, "__name__", None) or type(fn).__name__
