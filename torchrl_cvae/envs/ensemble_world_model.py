"""MBPO's probabilistic-ensemble world model as a TorchRL environment."""

from __future__ import annotations

from torchrl_cvae.envs.learned_model_env import LearnedModelEnv
from torchrl_cvae.modules.ensemble import GaussianEnsemble


class EnsembleWorldModel(LearnedModelEnv):
    """MBPO's environment model as a TorchRL ``ModelBasedEnvBase``; a drop-in for the CVAE's.

    A step draws one elite member of the :class:`~torchrl_cvae.modules.GaussianEnsemble` per row,
    uniformly at random, and predicts (Δs, r) with it: a Gaussian sample under
    ``ExplorationType.RANDOM`` (or none set, as in a plain ``rollout``), the member's mean under
    ``DETERMINISTIC``/``MEAN``/``MODE`` (the member is drawn in every mode, as in MBPO). It returns
    s' = s + Δs and r; ``terminated``/``done`` come from ``termination_fn(s, a, s')`` (default:
    never), ``truncated`` is always ``False``. Janner et al. 2019, "When to Trust Your Model:
    Model-Based Policy Optimization", arXiv:1906.08253; Chua et al. 2018, arXiv:1805.12114.

    The key schema, start states, partial resets, input checks and specs are those of
    :class:`~torchrl_cvae.CVAEWorldModel` (both are :class:`~torchrl_cvae.envs.LearnedModelEnv`),
    so rollout code runs unchanged on either. ``ensemble.rollout_mode`` picks how a step is
    computed (``"sampled"``: only the drawn members; ``"all"``: every member, then pick), with the
    same result.

    Args:
        ensemble: the :class:`~torchrl_cvae.modules.GaussianEnsemble` (shared, not copied).

    Keyword Args:
        observation_spec: spec of one observation, shape ``[obs_dim]`` (float32).
        action_spec: spec of one action, shape ``[act_dim]``.
        reward_spec: spec of the reward. Default: unbounded ``[1]``.
        termination_fn: ``fn(s, a, s') -> bool [*batch, 1]``. Default: never terminates.
        device: where the env and the model live. Default: the ensemble's device.
        batch_size: a fixed batch size, or ``None`` (default) for any batch.
        validate_inputs: check each step's inputs. Default: ``True``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.envs import GymEnv, TransformedEnv, DoubleToFloat
        >>> from torchrl.envs.utils import check_env_specs
        >>> real_env = TransformedEnv(GymEnv("InvertedPendulum-v5"), DoubleToFloat())
        >>> model_env = EnsembleWorldModel.from_env(real_env, num_members=3, num_elites=2,
        ...                                         num_cells=(32,), weight_decays=(1e-4, 1e-4))
        >>> start = TensorDict(observation=torch.zeros(16, 4), batch_size=[16])
        >>> model_env.rollout(5, tensordict=start, set_state=True).shape
        torch.Size([16, 5])
        >>> check_env_specs(model_env, tensordict=model_env.reset(start, set_state=True))
    """

    world_model: GaussianEnsemble
    model_class = GaussianEnsemble

    @property
    def ensemble(self) -> GaussianEnsemble:
        """The underlying :class:`~torchrl_cvae.modules.GaussianEnsemble`."""
        return self.world_model
