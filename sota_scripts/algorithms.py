"""Each algorithm as a recipe of optional parts, built from the config by small ``make_*`` factories.

An algorithm is the combination of the config's parts, not code of its own:

=================  ============================  ===================  ===========
``algorithm=``     world model (``model=``)      adaptation           policy
=================  ============================  ===================  ===========
``cvae_mbpo``      CVAE                          MMD (eq. 10)         SAC
``cvae_no_adapt``  CVAE                          none                 SAC
``mbpo``           probabilistic ensemble        none                 SAC
``ampo``           probabilistic ensemble        MMD (last hidden)    SAC
``sac``            none                          none                 SAC
``ddpg``           none                          none                 DDPG
=================  ============================  ===================  ===========

Any model-based algorithm can gate its rollouts per sample (``gate=macura`` or ``gate=m2ac``).
The loop of ``cvae_mbpo.py`` asks a :class:`Recipe` only whether it has a world model and whether
it has an adapter; everything else goes through the small contracts of
:mod:`torchrl_cvae.trainers.protocols`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from omegaconf import DictConfig
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase

from torchrl_cvae import CVAEWorldModel, EnsembleWorldModel
from torchrl_cvae.data import M2ACGate, MACURAGate, ModelRollout
from torchrl_cvae.envs import LearnedModelEnv, get_task, get_termination_fn
from torchrl_cvae.evaluation import uncertainty_signal
from torchrl_cvae.modules import (
    make_ddpg_actor,
    make_ddpg_exploration_policy,
    make_sac_actor,
    make_sac_qvalue,
)
from torchrl_cvae.trainers import (
    CVAEModelTrainer,
    DDPGUpdater,
    EnsembleModelTrainer,
    MMDAdapter,
    SACUpdater,
)
from torchrl_cvae.trainers.protocols import Adapter, ModelTrainer, PolicyUpdater


@dataclass
class Recipe:
    """The parts of one algorithm. ``policy`` acts deterministically in evaluation and in model
    rollouts' exploration mode; ``exploration_policy`` is what the collector runs."""

    policy: TensorDictModuleBase
    exploration_policy: TensorDictModuleBase
    updater: PolicyUpdater
    utd_ratio: int
    real_ratio: float = 1.0
    model_env: LearnedModelEnv | None = None
    model_trainer: ModelTrainer | None = None
    rollout: ModelRollout | None = None
    adapter: Adapter | None = None
    metric_columns: tuple[str, ...] = field(default=())

    @property
    def has_world_model(self) -> bool:
        return self.model_env is not None

    def stateful_parts(self) -> dict[str, object]:
        """The parts a checkpoint holds, by name (each has ``state_dict`` / ``load_state_dict``)."""
        parts: dict[str, object] = dict(updater=self.updater)
        if self.model_env is not None:
            parts.update(world_model=self.model_env.world_model, model_trainer=self.model_trainer)
        if self.rollout is not None and self.rollout.gate is not None:
            parts["rollout"] = self.rollout  # a gate's state (MACURA's threshold history)
        if self.adapter is not None:
            parts["adapter"] = self.adapter
        return parts


def make_recipe(cfg: DictConfig, env: EnvBase, device: torch.device) -> Recipe:
    """The algorithm ``cfg`` describes, sized for ``env``."""
    policy, exploration, updater = make_policy(cfg, env, device)
    columns = [f"policy/{k}" for k in updater.metric_keys]
    if cfg.model is None:
        return Recipe(
            policy=policy,
            exploration_policy=exploration,
            updater=updater,
            utd_ratio=cfg.task.model_free_utd_ratio,
            metric_columns=tuple(columns),
        )
    model_env = make_world_model(cfg, env, device)
    trainer = make_model_trainer(cfg, model_env)
    rollout = make_rollout(cfg, model_env)
    adapter = make_adapter(cfg, model_env) if cfg.adaptation is not None else None
    columns += [f"model/{k}" for k in (*trainer.metric_keys, *rollout.metric_keys)]
    if adapter is not None:
        columns += [f"model/{k}" for k in adapter.metric_keys]
    return Recipe(
        policy=policy,
        exploration_policy=exploration,
        updater=updater,
        utd_ratio=cfg.task.utd_ratio,
        real_ratio=cfg.rollout.real_ratio,
        model_env=model_env,
        model_trainer=trainer,
        rollout=rollout,
        adapter=adapter,
        metric_columns=tuple(columns),
    )


# ------------------------------------------------------------------------------ world models


def make_world_model(cfg: DictConfig, env: EnvBase, device: torch.device) -> LearnedModelEnv:
    m = cfg.model
    common = dict(
        termination_fn=get_termination_fn(get_task(cfg.task.name).termination),
        device=device,
        validate_inputs=False,  # inputs come from our own buffers; skip the per-step checks
        normalize_targets=m.normalize_targets,
    )
    if m.name == "cvae":
        return CVAEWorldModel.from_env(
            env,
            latent_dim=m.latent_dim,
            encoder_cells=tuple(m.encoder_cells),
            prior_cells=tuple(m.prior_cells),
            decoder_cells=tuple(m.decoder_cells),
            **common,
        )
    return EnsembleWorldModel.from_env(
        env,
        num_members=m.num_members,
        num_elites=m.num_elites,
        num_cells=tuple(m.num_cells),
        weight_decays=tuple(m.weight_decays),
        rollout_mode=m.rollout_mode,
        **common,
    )


def make_model_trainer(cfg: DictConfig, model_env: LearnedModelEnv) -> ModelTrainer:
    m = cfg.model
    common = dict(
        lr=m.lr,
        batch_size=m.batch_size,
        holdout_ratio=m.holdout_ratio,
        max_holdout=m.max_holdout,
        max_epochs=m.max_epochs,
        patience=m.patience,
        min_improvement=m.min_improvement,
        bound_coeff=m.bound_coeff,
        compile=m.compile,
    )
    if m.name == "cvae":
        return CVAEModelTrainer(
            model_env.world_model,
            weight_decay=m.weight_decay,
            distill=m.distill,
            finetune_nll=m.finetune_nll,
            kl_coeff=m.kl_coeff,
            num_samples=m.num_samples,
            early_stopping_metric=m.early_stopping_metric,
            **common,
        )
    return EnsembleModelTrainer(model_env.world_model, bootstrap=m.bootstrap, **common)


def make_rollout(cfg: DictConfig, model_env: LearnedModelEnv) -> ModelRollout:
    """MBPO's branched rollouts, or rollouts gated per sample by the model's uncertainty."""
    g = cfg.gate
    if g is None:
        return ModelRollout()
    gate = MACURAGate(g.xi, g.zeta, history=g.history) if g.name == "macura" else M2ACGate()
    return ModelRollout(
        gate,
        uncertainty_signal(model_env.world_model, g.signal, num_draws=g.draws),  # validate named it
        max_horizon=max(cfg.task.rollout_schedule[2:]),
    )


def make_adapter(cfg: DictConfig, model_env: LearnedModelEnv) -> Adapter:
    """MMD adaptation of the world model's features (the CVAE's prior, or the ensemble's last
    hidden layer as in AMPO)."""
    a = cfg.adaptation
    return MMDAdapter(
        model_env.world_model,
        lr=a.lr,
        betas=(a.beta1, 0.999),
        batch_size=a.batch_size,
        coeff=a.coeff,
        bandwidths=tuple(a.bandwidths),
        feature=a.feature,
        update=a["update"],
    )


# ---------------------------------------------------------------------------------- policies


def make_policy(cfg: DictConfig, env: EnvBase, device: torch.device):
    """``(policy, exploration_policy, updater)`` of SAC (twin Q, auto-entropy with the task's
    target, soft targets) or DDPG (deterministic actor, Gaussian exploration noise)."""
    p = cfg.policy
    obs_dim = env.observation_spec["observation"].shape[-1]
    action_spec = env.action_spec_unbatched.to(device)
    cells = tuple(p.num_cells)
    qvalue = make_sac_qvalue(obs_dim, action_spec.shape[-1], num_cells=cells).to(device)
    common = dict(action_spec=action_spec, gamma=p.gamma, tau=p.tau, compile=cfg.compile)
    if p.name == "sac":
        actor = make_sac_actor(obs_dim, action_spec, num_cells=cells).to(device)
        updater = SACUpdater(
            actor,
            qvalue,
            actor_lr=p.lr,
            critic_lr=p.lr,
            alpha_lr=p.lr,
            alpha_init=p.alpha_init,
            target_entropy=cfg.task.target_entropy,
            **common,
        )
        return actor, actor, updater  # SAC explores by sampling its own distribution
    actor = make_ddpg_actor(obs_dim, action_spec, num_cells=cells).to(device)
    updater = DDPGUpdater(actor, qvalue, actor_lr=p.lr, critic_lr=p.lr, **common)
    return actor, make_ddpg_exploration_policy(actor, action_spec, sigma=p.noise_sigma), updater
