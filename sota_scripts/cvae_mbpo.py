"""CVAE-MBPO: Algorithm 1 of the paper with TorchRL components (method.md §4-5, §8).

    python sota_scripts/cvae_mbpo.py                        # InvertedPendulum, 150-step episodes
    python sota_scripts/cvae_mbpo.py task=hopper seed=1      # any task of configs/task
    python sota_scripts/cvae_mbpo.py algorithm=cvae_no_adapt # the ablation without MMD
    python sota_scripts/cvae_mbpo.py preset=smoke            # under a minute on 2 CPU cores
    python sota_scripts/cvae_mbpo.py resume=true             # continue the run in run_dir

Each evaluation appends a row to <run_dir>/metrics.csv (columns: mbpo_utils.COLUMNS); the
resolved config is <run_dir>/config.yaml, the checkpoint <run_dir>/checkpoint.pt.
"""

from __future__ import annotations

import os
import sys
import time
import warnings

import hydra
import torch
from mbpo_config import ConfigError, validate
from mbpo_utils import (
    COLUMNS,
    SAC_METRICS,
    Cadence,
    PhaseTimer,
    evaluate,
    make_buffers,
    make_collector,
    make_env,
    make_model_trainer,
    make_sac,
    make_wandb_logger,
    make_world_model,
    restore_run_state,
    run_state,
)
from omegaconf import DictConfig
from run_dir import RunError, load_run_checkpoint, prepare_run_dir
from tqdm.auto import tqdm

from torchrl_cvae.data import (
    TRANSITION_KEYS,
    branched_rollout,
    drop_nonfinite,
    rollout_length,
    sample_mixed,
)
from torchrl_cvae.record import MetricsCSV
from torchrl_cvae.utils import save_checkpoint

# tensordict 0.14 reads a deprecated dynamo flag whenever torch.compile traces a module: noise only.
warnings.filterwarnings("ignore", message=".*inline_inbuilt_nn_modules is deprecated")


def train(cfg: DictConfig) -> str:
    # ---------------------------------------------------------------------------- setup
    device = torch.device(
        "cuda"
        if cfg.device == "auto" and torch.cuda.is_available()
        else "cpu"
        if cfg.device == "auto"
        else cfg.device
    )
    files = prepare_run_dir(cfg)  # refuses before any work; writes config.yaml
    torch.manual_seed(cfg.seed)

    # ---------------------------------------------------------------------------- build
    train_env = make_env(cfg, cfg.seed, device)
    eval_env = make_env(cfg, cfg.seed + 10_000, device)
    model_env = make_world_model(cfg, train_env, device)
    model_trainer = make_model_trainer(cfg, model_env)
    actor, sac = make_sac(cfg, train_env, device)
    real_rb, model_rb = make_buffers(cfg, device)
    collector = make_collector(cfg, train_env, actor, device)
    metrics_csv = MetricsCSV(files.metrics, COLUMNS)
    wandb = make_wandb_logger(cfg, files.run_dir) if cfg.logger.backend == "wandb" else None
    cadence, timer = Cadence(cfg), PhaseTimer()
    counters = dict(
        env_steps=0,
        sac_updates=0,
        model_rounds=0,
        nonfinite_predictions=0,
        nonfinite_env_steps=0,
        wall_time=0.0,
    )
    # What the loop accumulates towards the next CSV row; checkpointed, so that a run resumed
    # from a checkpoint between two rows writes the same next row as an uninterrupted one.
    loop = dict(model_metrics={}, sac_sums={}, sac_count=0, episode_return=float("nan"))
    # What a checkpoint holds (besides the counters), by name.
    parts = dict(
        model_env=model_env,
        model_trainer=model_trainer,
        sac=sac,
        real_rb=real_rb,
        model_rb=model_rb,
        collector=collector,
        metrics_csv=metrics_csv,
    )
    if cfg.resume:
        saved_counters, saved_loop = restore_run_state(
            load_run_checkpoint(files.checkpoint), **parts
        )
        counters |= saved_counters
        loop = saved_loop or loop
        timer.seconds.update(loop.pop("phase_seconds", {}))
    utd, batch_size, real_ratio = cfg.sac.utd_ratio, cfg.sac.batch_size, cfg.sac.real_ratio

    def save() -> None:
        loop["phase_seconds"] = dict(timer.seconds)
        save_checkpoint(files.checkpoint, run_state(counters=counters, loop=loop, **parts))
        del loop["phase_seconds"]

    # ---------------------------------------------------------------------------- loop
    bar = tqdm(
        total=cfg.total_frames,
        initial=counters["env_steps"],
        disable=not cfg.progress,
        desc=f"{cfg.algorithm.name}/{cfg.task.name}",
        unit="step",
    )
    start_wall, collected = time.perf_counter() - counters["wall_time"], iter(collector)
    while counters["env_steps"] < cfg.total_frames:
        # Real env steps -> real buffer (D_env).
        with timer("env"):
            batch = next(collected).reshape(-1)
            kept, dropped = drop_nonfinite(batch.select(*TRANSITION_KEYS))
            if len(kept):
                real_rb.extend(kept)
        env_steps = counters["env_steps"] = counters["env_steps"] + batch.numel()
        done = batch["next", "done"].squeeze(-1)
        if done.any():
            loop["episode_return"] = batch["next", "episode_reward"][done][-1].item()
        if dropped:  # NonFiniteGuard ended those episodes; the transitions never enter D_env
            counters["nonfinite_env_steps"] += dropped
            if counters["nonfinite_env_steps"] > cfg.max_nonfinite_env_steps:
                raise FloatingPointError(
                    f"the real env returned {counters['nonfinite_env_steps']} non-finite "
                    f"transitions (max_nonfinite_env_steps={cfg.max_nonfinite_env_steps}); check "
                    f"the simulator and its wrappers. The last checkpoint ({files.checkpoint}) "
                    "holds the state before."
                )
        epoch = cadence.epoch(env_steps)

        if cadence.should_train_model(env_steps):
            # Model-training round (§4 steps 1-4) on all real data.
            real = real_rb[:]  # all real transitions, for training and for adaptation
            with timer("model_train"):
                model_metrics = loop["model_metrics"] = model_trainer.train(real)
            # Branched rollouts of k steps from real start states -> model buffer (D_model).
            with timer("rollout"):
                k = rollout_length(epoch, cfg.rollout.schedule)
                fake = branched_rollout(model_env, actor, real_rb.sample(cfg.rollout.batch_size), k)
                fake, dropped = drop_nonfinite(fake)
                counters["nonfinite_predictions"] += dropped
                model_rb.extend(fake)
            model_metrics["rollout_length"] = k
            counters["model_rounds"] += 1
            # MMD adaptation (§4 step 5, eq. 10): prior features of simulated (s, a) -> real.
            stop = cfg.model.mmd.stop_epoch
            if cfg.algorithm.mmd_adaptation and (stop is None or epoch < stop):
                with timer("adapt"):
                    model_metrics.update(
                        model_trainer.adapt(
                            real,
                            model_rb[:].select("observation", "action"),
                            steps=cfg.model.mmd.steps,
                        )
                    )

        if cadence.should_update_policy(env_steps):
            # G SAC updates per env step, each on an exact real_ratio mix of real and model data.
            with timer("sac"):
                for _ in range(batch.numel() * utd):
                    out = sac.update(sample_mixed(real_rb, model_rb, batch_size, real_ratio))
                    if not out["skipped"]:
                        for key in SAC_METRICS:
                            loop["sac_sums"][key] = loop["sac_sums"].get(key, 0.0) + out[key]
                        loop["sac_count"] += 1
                    elif sac.consecutive_skips >= cfg.max_consecutive_nonfinite:
                        raise FloatingPointError(
                            f"{sac.consecutive_skips} SAC updates in a row had non-finite losses "
                            f"or gradients (max_consecutive_nonfinite={cfg.max_consecutive_nonfinite});"
                            f" the last checkpoint ({files.checkpoint}) holds the last finite state."
                        )
                counters["sac_updates"] += batch.numel() * utd
            collector.update_policy_weights_()

        if cadence.should_evaluate(env_steps):
            with timer("eval"):
                row = evaluate(eval_env, actor, episodes=cfg.eval_episodes, seed=cfg.seed + 10_000)
            counters["wall_time"] = time.perf_counter() - start_wall
            row.update(
                {
                    "env_steps": env_steps,
                    "epoch": epoch,
                    "train/episode_return": loop["episode_return"],
                    "train/nonfinite_env_steps": counters["nonfinite_env_steps"],
                    "sac/updates": counters["sac_updates"],
                    "sac/skipped_updates": sac.skipped_updates,
                    "model/rounds": counters["model_rounds"],
                    "model/buffer_size": len(model_rb),
                    "model/nonfinite_predictions": counters["nonfinite_predictions"],
                    "wall_time": counters["wall_time"],
                },
                **{f"sac/{k}": float(v) / loop["sac_count"] for k, v in loop["sac_sums"].items()},
                **{
                    f"model/{k}": v
                    for k, v in loop["model_metrics"].items()
                    if f"model/{k}" in COLUMNS
                },
                **timer.pop(),
            )
            metrics_csv.write(row)
            if wandb is not None:
                wandb.log_metrics({k: v for k, v in row.items() if v == v}, step=env_steps)
            loop["sac_sums"], loop["sac_count"] = {}, 0
            bar.set_postfix(
                eval_return=f"{row['eval/return_mean']:.1f}",
                epoch=epoch,
                **{f"t_{k[5:]}": f"{row[k]:.1f}s" for k in row if k.startswith("time/")},
            )
        bar.update(batch.numel())
        if cadence.should_checkpoint(env_steps):
            save()

    # ---------------------------------------------------------------------------- teardown
    counters["wall_time"] = time.perf_counter() - start_wall
    save()
    bar.close()
    collector.shutdown()
    for env in (train_env, eval_env):
        if not env.is_closed:
            env.close()
    if wandb is not None:
        wandb.experiment.finish()
    return files.run_dir


@hydra.main(version_base="1.3", config_path="../configs", config_name="cvae_mbpo")
def main(cfg: DictConfig) -> None:
    try:
        cfg = validate(cfg)
    except ConfigError as err:
        sys.exit(f"config error: {err}")
    try:
        run_dir = train(cfg)
    except (RunError, FloatingPointError) as err:  # says what to do; a traceback adds nothing
        sys.exit(f"error: {err}")
    print(f"results: {os.path.join(run_dir, 'metrics.csv')} (config.yaml, checkpoint.pt beside it)")


if __name__ == "__main__":
    main()
