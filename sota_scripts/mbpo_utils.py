"""``make_*`` factories and small helpers of ``cvae_mbpo.py``: the only place that reads the config."""

from __future__ import annotations

import copy
import math
import time
from collections import defaultdict
from contextlib import contextmanager

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import DoubleToFloat, GymEnv, RewardSum, StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_cvae import CVAEWorldModel
from torchrl_cvae.envs import NonFiniteGuard
from torchrl_cvae.envs.termination import get_termination_fn
from torchrl_cvae.modules.sac_networks import make_sac_actor, make_sac_qvalue
from torchrl_cvae.trainers import CVAEModelTrainer, SACUpdater

# ----------------------------------------------------------------------------- environments


def make_env(cfg: DictConfig, seed: int, device: torch.device) -> TransformedEnv:
    """The real env: Gymnasium's TimeLimit at ``task.max_episode_steps`` (truncation, never
    termination), float32 observations, episodes truncated at a non-finite step (the step is then
    dropped from the real buffer), a step counter and the episode return."""
    env = GymEnv(cfg.task.env_id, max_episode_steps=cfg.task.max_episode_steps, device=device)
    env = TransformedEnv(env, DoubleToFloat())
    env.append_transform(NonFiniteGuard())
    env.append_transform(StepCounter())
    env.append_transform(RewardSum())
    env.set_seed(seed)
    return env


@torch.no_grad()
def evaluate(env: TransformedEnv, actor, *, episodes: int, seed: int) -> dict[str, float]:
    """``episodes`` complete deterministic episodes, the i-th reset with seed ``seed + i``."""
    returns, lengths = [], []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for i in range(episodes):
            env.set_seed(seed + i)
            rollout = env.rollout(10**7, policy=actor, break_when_any_done=True)
            returns.append(rollout["next", "reward"].sum().item())
            lengths.append(rollout.shape[-1])
    mean = sum(returns) / episodes
    std = math.sqrt(sum((r - mean) ** 2 for r in returns) / episodes)
    return {
        "eval/return_mean": mean,
        "eval/return_std": std,
        "eval/episode_length": sum(lengths) / episodes,
    }


# ------------------------------------------------------------------------------ world model


def make_world_model(cfg: DictConfig, env: TransformedEnv, device: torch.device) -> CVAEWorldModel:
    m = cfg.model
    return CVAEWorldModel.from_env(
        env,
        termination_fn=get_termination_fn(cfg.task.termination_fn),
        device=device,
        validate_inputs=False,  # inputs come from our own buffers; skip the per-step checks
        latent_dim=m.latent_dim,
        encoder_cells=tuple(m.encoder_cells),
        prior_cells=tuple(m.prior_cells),
        decoder_cells=tuple(m.decoder_cells),
        normalize_targets=m.normalize_targets,
    )


def make_model_trainer(cfg: DictConfig, model_env: CVAEWorldModel) -> CVAEModelTrainer:
    m = cfg.model
    return CVAEModelTrainer(
        model_env.cvae,
        lr=m.lr,
        weight_decay=m.weight_decay,
        batch_size=m.batch_size,
        holdout_ratio=m.holdout_ratio,
        max_holdout=m.max_holdout,
        max_epochs=m.max_epochs,
        patience=m.patience,
        min_improvement=m.min_improvement,
        distill=m.distill,
        finetune_nll=m.finetune_nll,
        kl_coeff=m.kl_coeff,
        num_samples=m.num_samples,
        bound_coeff=m.bound_coeff,
        early_stopping_metric=m.early_stopping_metric,
        mmd_lr=m.mmd.lr,
        mmd_betas=(m.mmd.beta1, 0.999),
        mmd_coeff=m.mmd.coeff,
        mmd_bandwidths=tuple(m.mmd.bandwidths),
        mmd_feature=m.mmd.feature,
        mmd_update=m.mmd["update"],
    )


# -------------------------------------------------------------------------------------- SAC


def make_sac(cfg: DictConfig, env: TransformedEnv, device: torch.device):
    """The SAC actor and its updater (twin Q, auto-entropy with the task's target, soft targets)."""
    obs_dim = env.observation_spec["observation"].shape[-1]
    action_spec = env.action_spec_unbatched.to(device)
    actor = make_sac_actor(obs_dim, action_spec, num_cells=tuple(cfg.sac.num_cells)).to(device)
    qvalue = make_sac_qvalue(obs_dim, action_spec.shape[-1], num_cells=tuple(cfg.sac.num_cells)).to(
        device
    )
    updater = SACUpdater(
        actor,
        qvalue,
        action_spec=action_spec,
        gamma=cfg.sac.gamma,
        tau=cfg.sac.tau,
        actor_lr=cfg.sac.lr,
        critic_lr=cfg.sac.lr,
        alpha_lr=cfg.sac.lr,
        alpha_init=cfg.sac.alpha_init,
        target_entropy=cfg.sac.target_entropy,
        compile=cfg.compile,
    )
    return actor, updater


# ------------------------------------------------------------------- buffers and collector


def make_buffers(cfg: DictConfig, device: torch.device):
    """The real buffer keeps every real transition; the model buffer ``retain_epochs`` epochs of
    rollouts (MBPO's sizing, at the schedule's longest k)."""
    r = cfg.rollout
    rounds_per_epoch = max(r.epoch_length // r.model_train_freq, 1)
    model_capacity = (
        r.batch_size * max(r.schedule[2], r.schedule[3]) * rounds_per_epoch * r.retain_epochs
    )
    real = TensorDictReplayBuffer(storage=LazyTensorStorage(cfg.total_frames, device=device))
    model = TensorDictReplayBuffer(storage=LazyTensorStorage(model_capacity, device=device))
    return real, model


def make_collector(cfg: DictConfig, env: TransformedEnv, actor, device: torch.device) -> Collector:
    """TorchRL's collector: uniform-random actions for ``task.init_random_frames``, then the actor.

    ``num_collectors > 1`` runs that many env copies in worker processes (MultiSyncCollector).
    """
    common = dict(
        frames_per_batch=cfg.frames_per_batch,
        total_frames=cfg.total_frames,
        init_random_frames=cfg.task.init_random_frames,
        device=device,
        auto_register_policy_transforms=False,
    )
    if cfg.num_collectors == 1:
        return Collector(env, actor, **common)
    seeds = [cfg.seed + 1000 * (i + 1) for i in range(cfg.num_collectors)]
    makers = [(lambda s=s: make_env(cfg, s, device)) for s in seeds]
    return Collector(makers, actor, num_collectors=cfg.num_collectors, sync=True, **common)


# ------------------------------------------------------------------------ cadence and timing


class Cadence:
    """Named checks of the training loop, all in real env steps."""

    def __init__(self, cfg: DictConfig) -> None:
        self.init_random_frames = cfg.task.init_random_frames
        self.model_train_freq = cfg.task.model_train_freq
        self.epoch_length = cfg.task.epoch_length
        self.eval_every = cfg.eval_every
        self.checkpoint_every_epochs = cfg.checkpoint_every_epochs

    def should_train_model(self, env_steps: int) -> bool:
        return env_steps >= self.init_random_frames and env_steps % self.model_train_freq == 0

    def should_update_policy(self, env_steps: int) -> bool:
        return env_steps >= self.init_random_frames

    def should_evaluate(self, env_steps: int) -> bool:
        return env_steps % self.eval_every == 0

    def epoch(self, env_steps: int) -> int:
        return env_steps // self.epoch_length

    def should_checkpoint(self, env_steps: int) -> bool:
        every = self.checkpoint_every_epochs
        return every > 0 and env_steps % (every * self.epoch_length) == 0


class PhaseTimer:
    """Seconds per named phase since the last :meth:`pop`."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)

    @contextmanager
    def __call__(self, phase: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[phase] += time.perf_counter() - start

    def pop(self) -> dict[str, float]:
        out = {f"time/{k}": v for k, v in self.seconds.items()}
        self.seconds = defaultdict(float)
        return out


# ------------------------------------------------------------------------------- logging

PHASES = ("env", "model_train", "rollout", "adapt", "sac", "eval")
MODEL_METRICS = (
    "holdout_elbo",
    "holdout_prior_kl",
    "distill_holdout_prior_kl",
    "holdout_env_nll",
    "holdout_one_step_mse",
    "holdout_zero_change_mse",
    "holdout_reward_mse",
    "elbo_epochs",
    "distill_epochs",
    "nll_epochs",
    "seconds",
    "mmd_first",
    "mmd_last",
    "nonfinite_steps",
)
SAC_METRICS = ("loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy")
#: The columns of ``metrics.csv``, one row per evaluation. ``time/*`` and ``wall_time`` are
#: seconds; every other column is a deterministic function of the seed and the config on CPU.
COLUMNS = (
    "env_steps",
    "epoch",
    "eval/return_mean",
    "eval/return_std",
    "eval/episode_length",
    "train/episode_return",
    "train/nonfinite_env_steps",
    *(f"sac/{k}" for k in SAC_METRICS),
    "sac/updates",
    "sac/skipped_updates",
    *(f"model/{k}" for k in MODEL_METRICS),
    "model/rounds",
    "model/rollout_length",
    "model/buffer_size",
    "model/nonfinite_predictions",
    *(f"time/{p}" for p in PHASES),
    "wall_time",
)
TIME_COLUMNS = tuple(
    c for c in COLUMNS if c.startswith("time/") or c in ("wall_time", "model/seconds")
)


def make_wandb_logger(cfg: DictConfig, run_dir: str):
    """TorchRL's W&B logger (``logger.backend=wandb``), offline unless ``logger.mode=online``."""
    from torchrl.record.loggers import get_logger

    return get_logger(
        "wandb",
        logger_name=run_dir,
        experiment_name=f"{cfg.task.name}_{cfg.algorithm.name}_s{cfg.seed}",
        wandb_kwargs=dict(
            mode=cfg.logger.mode,
            project=cfg.logger.project,
            config=OmegaConf.to_container(cfg, resolve=True),
        ),
    )


# ---------------------------------------------------------------------------- checkpoints


def run_state(
    *, counters, loop, model_env, model_trainer, sac, real_rb, model_rb, collector, metrics_csv
) -> dict:
    """Everything a resumed run needs to continue exactly (single-process collection): the
    training state, and ``loop``, what the loop has accumulated towards its next CSV row."""
    from torchrl_cvae.envs.gym_state import get_gym_env_state
    from torchrl_cvae.utils import get_rng_state

    state = dict(
        counters=dict(counters),
        loop=copy.deepcopy(loop),
        cvae=model_env.cvae.state_dict(),
        model_trainer=model_trainer.state_dict(),
        sac=sac.state_dict(),
        real_rb=_buffer_state(real_rb),
        model_rb=_buffer_state(model_rb),
        rng=get_rng_state(),
        collector=collector.state_dict(),
        csv_rows=metrics_csv.rows,
    )
    if isinstance(collector, Collector) and hasattr(collector, "_carrier"):
        # The collector's carried step (current observation, step count, episode return) and the
        # simulator behind it: TorchRL does not serialise either (torchrl 0.14: `_carrier`).
        state["carrier"] = collector._carrier.clone()
        state["env"] = get_gym_env_state(collector.env)
    return state


def _buffer_state(rb: TensorDictReplayBuffer) -> dict:
    # The filled rows only (a lazily allocated storage holds uninitialised memory beyond them),
    # in storage order, plus the writer's cursor: extending a fresh buffer of the same capacity
    # with them and restoring the cursor rebuilds the same layout.
    data = rb[:].exclude("index").clone() if len(rb) else None
    return dict(data=data, writer=rb._writer.state_dict(), capacity=rb._storage.max_size)


def _load_buffer_state(rb: TensorDictReplayBuffer, state: dict) -> None:
    if state["data"] is not None:
        rb.extend(state["data"])
    if rb._storage.max_size == state["capacity"]:
        rb._writer.load_state_dict(state["writer"])
    elif len(rb) < state["writer"]["_write_count"]:
        # A resized buffer (the real one grows with total_frames) continues after its rows,
        # which is only the same history if the old buffer had never wrapped around.
        raise ValueError(
            f"cannot resume a buffer that wrapped around ({state['writer']['_write_count']} writes "
            f"into {state['capacity']} rows) with a new capacity of {rb._storage.max_size}."
        )


def restore_run_state(
    state: dict, *, model_env, model_trainer, sac, real_rb, model_rb, collector, metrics_csv
) -> tuple[dict, dict]:
    """Inverse of :func:`run_state`; returns the counters and the loop's accumulators."""
    from torchrl_cvae.envs.gym_state import set_gym_env_state
    from torchrl_cvae.utils import set_rng_state

    model_env.cvae.load_state_dict(state["cvae"])
    model_trainer.load_state_dict(state["model_trainer"])
    sac.load_state_dict(state["sac"])
    _load_buffer_state(real_rb, state["real_rb"])
    _load_buffer_state(model_rb, state["model_rb"])
    collector.load_state_dict(state["collector"])
    if "carrier" in state:
        collector._carrier = state["carrier"]
        set_gym_env_state(collector.env, state["env"])
    metrics_csv.truncate(state["csv_rows"])
    set_rng_state(state["rng"])
    return dict(state["counters"]), state.get("loop")  # None: saved before loops were saved
