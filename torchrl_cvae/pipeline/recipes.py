"""Each algorithm as a recipe of registered parts, built from the config.

An algorithm is a combination of the config's parts (``conf/algorithm/*.yaml``), not code of
its own:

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
Each part is looked up by its ``name`` in one :class:`~torchrl_cvae.pipeline.registry.Registry`
(:data:`WORLD_MODELS`, :data:`MODEL_TRAINERS`, :data:`ADAPTERS`, :data:`POLICIES`,
:data:`GATES`), which holds its schema, its builder and its checks. The loop asks a
:class:`Recipe` only whether it has a world model and whether it has an adapter; everything else
goes through the small contracts of :mod:`torchrl_cvae.trainers.protocols`.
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
    CVAE,
    GaussianEnsemble,
    make_ddpg_actor,
    make_ddpg_exploration_policy,
    make_sac_actor,
    make_sac_qvalue,
)
from torchrl_cvae.pipeline import schema
from torchrl_cvae.pipeline.registry import Registry
from torchrl_cvae.trainers import (
    CVAEModelTrainer,
    DDPGUpdater,
    EnsembleModelTrainer,
    MMDAdapter,
    SACUpdater,
)
from torchrl_cvae.trainers.protocols import Adapter, ModelTrainer, PolicyUpdater

#: ``model.name`` -> the world model (a :class:`~torchrl_cvae.envs.LearnedModelEnv`).
WORLD_MODELS = Registry("model", builds="a world-model env: build(cfg, env, device)")
#: ``model.name`` -> its model-training round (the section is the world model's).
MODEL_TRAINERS = Registry("model", builds="a model trainer: build(cfg, model_env)")
#: ``adaptation.name`` -> a model adapter.
ADAPTERS = Registry("adaptation", builds="an adapter: build(cfg, model_env)")
#: ``policy.name`` -> ``(policy, exploration_policy, updater)``.
POLICIES = Registry("policy", builds="a policy learner: build(cfg, env, device)")
#: ``gate.name`` -> a per-sample rollout gate.
GATES = Registry("gate", builds="a rollout gate: build(cfg)")
#: The registries that type a config section by its name (validation walks them).
PART_REGISTRIES = (WORLD_MODELS, POLICIES, ADAPTERS, GATES)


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
        """Whether the algorithm is model-based (it trains a world model and rolls out in it)."""
        return self.model_env is not None

    def attach_real_buffer(self, real_rb: object) -> None:
        """The world model draws its start states (branch starts, restarts of terminated
        branches) from the real buffer, as any TorchRL user's world model would."""
        if self.model_env is not None:
            self.model_env.set_start_states(real_rb)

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
    """The algorithm a validated ``cfg`` describes, sized for ``env``."""
    policy, exploration, updater = POLICIES[cfg.policy.name].build(cfg, env, device)
    columns = [f"policy/{k}" for k in updater.metric_keys]
    if cfg.model is None:
        return Recipe(
            policy=policy,
            exploration_policy=exploration,
            updater=updater,
            utd_ratio=cfg.task.model_free_utd_ratio,
            metric_columns=tuple(columns),
        )
    model_env = WORLD_MODELS[cfg.model.name].build(cfg, env, device)
    trainer = MODEL_TRAINERS[cfg.model.name].build(cfg, model_env)
    rollout = make_rollout(cfg, model_env)
    adapter = None
    if cfg.adaptation is not None:
        adapter = ADAPTERS[cfg.adaptation.name].build(cfg, model_env)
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


def make_rollout(cfg: DictConfig, model_env: LearnedModelEnv) -> ModelRollout:
    """MBPO's branched rollouts, or rollouts gated per sample by the model's uncertainty."""
    g = cfg.gate
    if g is None:
        return ModelRollout()
    return ModelRollout(
        GATES[g.name].build(cfg),
        uncertainty_signal(model_env.world_model, g.signal, num_draws=g.draws),  # validate named it
        max_horizon=max(cfg.task.rollout_schedule[2:]),
    )


# ------------------------------------------------------------------------------ world models


def _world_model_args(cfg: DictConfig, device: torch.device) -> dict:
    # What every world-model env takes from the task and the model section.
    return dict(
        termination_fn=get_termination_fn(get_task(cfg.task.name).termination),
        device=device,
        validate_inputs=False,  # inputs come from our own buffers; skip the per-step checks
        normalize_targets=cfg.model.normalize_targets,
    )


def _trainer_args(m: DictConfig) -> dict:
    # The model-training round and its early stopping, the same for every world model.
    return dict(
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


def build_cvae_world_model(cfg: DictConfig, env: EnvBase, device: torch.device) -> CVAEWorldModel:
    """The paper's CVAE world model (``model=cvae``)."""
    m = cfg.model
    return CVAEWorldModel.from_env(
        env,
        latent_dim=m.latent_dim,
        encoder_cells=tuple(m.encoder_cells),
        prior_cells=tuple(m.prior_cells),
        decoder_cells=tuple(m.decoder_cells),
        **_world_model_args(cfg, device),
    )


def build_ensemble_world_model(
    cfg: DictConfig, env: EnvBase, device: torch.device
) -> EnsembleWorldModel:
    """MBPO's probabilistic ensemble (``model=ensemble``)."""
    m = cfg.model
    return EnsembleWorldModel.from_env(
        env,
        num_members=m.num_members,
        num_elites=m.num_elites,
        num_cells=tuple(m.num_cells),
        weight_decays=tuple(m.weight_decays),
        rollout_mode=m.rollout_mode,
        **_world_model_args(cfg, device),
    )


def build_cvae_trainer(cfg: DictConfig, model_env: LearnedModelEnv) -> CVAEModelTrainer:
    """The CVAE's round: ELBO, prior distillation, NLL fine-tuning (eqs. 7-9)."""
    m = cfg.model
    return CVAEModelTrainer(
        model_env.world_model,
        weight_decay=m.weight_decay,
        distill=m.distill,
        finetune_nll=m.finetune_nll,
        kl_coeff=m.kl_coeff,
        num_samples=m.num_samples,
        early_stopping_metric=m.early_stopping_metric,
        **_trainer_args(m),
    )


def build_ensemble_trainer(cfg: DictConfig, model_env: LearnedModelEnv) -> EnsembleModelTrainer:
    """MBPO's round: Gaussian NLL of every member, elites by hold-out MSE."""
    m = cfg.model
    return EnsembleModelTrainer(model_env.world_model, bootstrap=m.bootstrap, **_trainer_args(m))


# ---------------------------------------------------------------------- adaptation and gates


def build_mmd_adapter(cfg: DictConfig, model_env: LearnedModelEnv) -> MMDAdapter:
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


def _critic(cfg: DictConfig, env: EnvBase, device: torch.device):
    # What both policy learners share: the sizes, the critic and the updater's settings.
    p = cfg.policy
    obs_dim = env.observation_spec["observation"].shape[-1]
    action_spec = env.action_spec_unbatched.to(device)
    qvalue = make_sac_qvalue(obs_dim, action_spec.shape[-1], num_cells=tuple(p.num_cells))
    common = dict(
        action_spec=action_spec,
        gamma=p.gamma,
        tau=p.tau,
        compile=cfg.compile,
        actor_lr=p.lr,
        critic_lr=p.lr,
    )
    return obs_dim, action_spec, qvalue.to(device), common


def build_sac(cfg: DictConfig, env: EnvBase, device: torch.device):
    """SAC: twin Q, auto-entropy with the task's target, soft targets; explores by sampling."""
    p = cfg.policy
    obs_dim, action_spec, qvalue, common = _critic(cfg, env, device)
    actor = make_sac_actor(obs_dim, action_spec, num_cells=tuple(p.num_cells)).to(device)
    updater = SACUpdater(
        actor,
        qvalue,
        alpha_lr=p.lr,
        alpha_init=p.alpha_init,
        target_entropy=cfg.task.target_entropy,
        **common,
    )
    return actor, actor, updater


def build_ddpg(cfg: DictConfig, env: EnvBase, device: torch.device):
    """DDPG: deterministic actor, Gaussian exploration noise."""
    p = cfg.policy
    obs_dim, action_spec, qvalue, common = _critic(cfg, env, device)
    actor = make_ddpg_actor(obs_dim, action_spec, num_cells=tuple(p.num_cells)).to(device)
    updater = DDPGUpdater(actor, qvalue, **common)
    exploration = make_ddpg_exploration_policy(actor, action_spec, sigma=p.noise_sigma)
    return actor, exploration, updater


# ---------------------------------------------------------------------------- registrations
# A world model's entry tells the gate which signals it has (its UncertaintyModel attributes).
WORLD_MODELS.register(
    "cvae",
    schema=schema.CVAEModelConfig,
    build=build_cvae_world_model,
    check=schema.check_cvae,
    uncertainty_signals=CVAE.uncertainty_signals,
    default_gate_signal=CVAE.default_gate_signal,
)
WORLD_MODELS.register(
    "ensemble",
    schema=schema.EnsembleModelConfig,
    build=build_ensemble_world_model,
    check=schema.check_ensemble,
    uncertainty_signals=GaussianEnsemble.uncertainty_signals,
    default_gate_signal=GaussianEnsemble.default_gate_signal,
)
MODEL_TRAINERS.register("cvae", schema=schema.CVAEModelConfig, build=build_cvae_trainer)
MODEL_TRAINERS.register("ensemble", schema=schema.EnsembleModelConfig, build=build_ensemble_trainer)
ADAPTERS.register("mmd", schema=schema.MMDConfig, build=build_mmd_adapter, check=schema.check_mmd)
POLICIES.register("sac", schema=schema.SACConfig, build=build_sac, check=schema.check_sac)
POLICIES.register("ddpg", schema=schema.DDPGConfig, build=build_ddpg, check=schema.check_ddpg)
GATES.register(
    "macura",
    schema=schema.MACURAGateConfig,
    build=lambda cfg: MACURAGate(cfg.gate.xi, cfg.gate.zeta, history=cfg.gate.history),
    check=schema.check_macura,
)
GATES.register("m2ac", schema=schema.M2ACGateConfig, build=lambda cfg: M2ACGate())
