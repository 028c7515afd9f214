"""A TorchRL env that steps a learned one-step model: the shared base of the world-model envs."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Categorical, Composite, TensorSpec, Unbounded
from torchrl.envs.model_based import ModelBasedEnvBase

from torchrl_cvae._utils import check_tensor
from torchrl_cvae.envs.termination import TerminationFn, no_termination
from torchrl_cvae.modules.cvae import PREDICTED_OBSERVATION, PREDICTED_REWARD


class LearnedModelEnv(ModelBasedEnvBase):
    """Roll out TorchRL policies in a learned model of ``(s, a) -> (s', r)``.

    ``world_model`` is any module with a ``step_module`` that reads ``observation`` and ``action``
    and writes ``("prediction", "observation")`` (s') and ``("prediction", "reward")``; the CVAE is
    one (:class:`~torchrl_cvae.CVAEWorldModel`), a probabilistic ensemble can be another. Termination
    comes from a known function of the transition, as in MBPO, never from the model.

    Reset takes its start states from the caller: ``env.reset(td)`` or
    ``env.rollout(H, policy, tensordict=td)`` with ``td["observation"]`` of shape
    ``[*batch, obs_dim]`` (a replay-buffer sample, say), any batch size. The env remembers them as a
    pool: when a branch terminates during ``rollout(..., break_when_any_done=False)``, TorchRL's
    partial reset restarts only that branch, from a state drawn at random from the pool, and the
    other branches continue. Every step of such a rollout is a valid model transition.

    Inputs are checked (key, shape, dtype, finiteness) and wrong ones raise with the expected and the
    actual value; ``validate_inputs=False`` skips the per-step checks on hot paths (the start states
    given to reset, once per rollout, are always checked).
    """

    def __init__(
        self,
        world_model: TensorDictModuleBase,
        *,
        observation_spec: TensorSpec,
        action_spec: TensorSpec,
        reward_spec: TensorSpec | None = None,
        termination_fn: TerminationFn | None = None,
        observation_key: str = "observation",
        action_key: str = "action",
        device: torch.device | str | None = None,
        batch_size: Sequence[int] | torch.Size | None = None,
        validate_inputs: bool = True,
    ) -> None:
        if not hasattr(world_model, "step_module"):
            raise TypeError(
                f"world_model must expose a `step_module` (got {type(world_model).__name__})."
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
        self._start_pool: torch.Tensor | None = None

    def rollout(self, max_steps: int, *args, tensordict: TensorDictBase | None = None, **kwargs):
        """:meth:`EnvBase.rollout`, accepting start states that carry dimension names.

        Start states are often sliced from an earlier rollout, whose batch dims are named
        ``"time"``; TorchRL would then fail on a duplicate ``"time"`` name, so names are dropped.
        """
        if tensordict is not None and any(name is not None for name in tensordict.names):
            tensordict = tensordict.rename(None)
        return super().rollout(max_steps, *args, tensordict=tensordict, **kwargs)

    # ----------------------------------------------------------------------------------- reset
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        name = type(self).__name__
        has_obs = tensordict is not None and self._observation_key in tensordict.keys()
        if has_obs:
            obs = check_tensor(
                tensordict,
                self._observation_key,
                last_dim=self.observation_dim,
                dtype=self._obs_dtype,
                where=f"{name}.reset",
                batch_shape=tensordict.batch_size,
            )
            obs = obs.to(self.device)
            self._start_pool = obs.detach().reshape(-1, self.observation_dim).clone()
            batch = tensordict.batch_size
        elif (
            tensordict is not None
            and "_reset" in tensordict.keys()
            and self._start_pool is not None
        ):
            # Partial reset inside a rollout: restart the done branches from pooled start states.
            batch = tensordict.batch_size
            index = torch.randint(self._start_pool.shape[0], batch, device=self.device)
            obs = self._start_pool[index]
        else:
            raise ValueError(
                f"{name}.reset needs start states: pass a tensordict holding {self._observation_key!r} "
                f"of shape [*batch, {self.observation_dim}] (e.g. a replay-buffer sample of real "
                "states), as in env.rollout(H, policy, tensordict=start)."
            )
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
        terminated = self.termination_fn(obs, action, next_obs).to(torch.bool)
        if terminated.shape != (*batch, 1):
            raise ValueError(
                f"termination_fn must return a bool tensor of shape {[*batch, 1]}, "
                f"got {list(terminated.shape)}."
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
        # Sampling uses torch's global generator: torch.manual_seed makes rollouts reproducible.
        return None
