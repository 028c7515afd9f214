"""The CVAE world model as a TorchRL environment."""

from __future__ import annotations

from torchrl_cvae.envs.learned_model_env import LearnedModelEnv
from torchrl_cvae.modules.cvae import CVAE


class CVAEWorldModel(LearnedModelEnv):
    """The paper's environment model as a TorchRL ``ModelBasedEnvBase``: prior → z → decoder.

    A step maps (s, a) through the prior p_θ̂(z|s,a), samples z, decodes (Δs, r) with
    p_φ(Δs, r|z, s, a) and returns s' = s + Δs (eq. 6) and r; ``terminated``/``done`` come from
    ``termination_fn(s, a, s')`` (default: never), ``truncated`` is always ``False`` (the rollout
    length sets the horizon). Under ``ExplorationType.RANDOM`` (or none set, as in a plain
    ``rollout``) z and (Δs, r) are sampled; under ``DETERMINISTIC``/``MEAN``/``MODE`` the means are used.

    Reset takes start states from the caller, any non-empty batch size (an empty one raises a
    ``ValueError``), and the env is not batch-locked; see
    :class:`~torchrl_cvae.envs.LearnedModelEnv` for partial resets and input checks.

    Args:
        cvae: the :class:`~torchrl_cvae.modules.CVAE` (shared, not copied: training it updates the env).

    Keyword Args:
        observation_spec: spec of one observation, shape ``[obs_dim]`` (float32).
        action_spec: spec of one action, shape ``[act_dim]``.
        reward_spec: spec of the reward. Default: unbounded ``[1]``.
        termination_fn: ``fn(s, a, s') -> bool [*batch, 1]``. Default: never terminates.
        device: where the env and the model live. Default: the CVAE's device. The CVAE is moved there.
        batch_size: a fixed batch size, or ``None`` (default) for any batch.
        validate_inputs: check keys, shapes, dtypes (the action's must be ``action_spec``'s) and
            finiteness of each step's inputs (start states and the output of ``termination_fn``
            are always checked). Default: ``True``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.envs import GymEnv, TransformedEnv, DoubleToFloat
        >>> from torchrl.envs.utils import check_env_specs
        >>> real_env = TransformedEnv(GymEnv("InvertedPendulum-v5"), DoubleToFloat())
        >>> model_env = CVAEWorldModel.from_env(real_env, encoder_cells=(32,), prior_cells=(32,),
        ...                                     decoder_cells=(32,))
        >>> start = TensorDict(observation=torch.zeros(16, 4), batch_size=[16])
        >>> model_env.rollout(5, tensordict=start, set_state=True).shape
        torch.Size([16, 5])
        >>> check_env_specs(model_env, tensordict=model_env.reset(start, set_state=True))
    """

    world_model: CVAE
    model_class = CVAE

    @property
    def cvae(self) -> CVAE:
        """The underlying :class:`~torchrl_cvae.modules.CVAE`."""
        return self.world_model
