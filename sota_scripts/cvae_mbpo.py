"""Model-based RL with a CVAE world model, and its baselines, through one loop (docs/method.md).

    python sota_scripts/cvae_mbpo.py                        # CVAE-MBPO, InvertedPendulum, 150 steps
    python sota_scripts/cvae_mbpo.py task=hopper seed=1      # any task of configs/task
    python sota_scripts/cvae_mbpo.py algorithm=mbpo          # cvae_mbpo | cvae_no_adapt | mbpo |
                                                             #   ampo | sac | ddpg
    python sota_scripts/cvae_mbpo.py preset=smoke            # under a minute on 2 CPU cores
    python sota_scripts/cvae_mbpo.py resume=true             # continue the run in run_dir
    python sota_scripts/cvae_mbpo.py -m seed=0,1,2 algorithm=cvae_mbpo,sac \
        hydra/launcher=local resume=auto                     # a sweep, 2 runs at a time;
                                                             #   re-launched, it skips what finished

The loop is MBPO's (Janner et al. 2019, Algorithm 2), which the paper's Algorithm 1 follows: real
steps into D_env; every ``model_train_freq`` steps a model round, branched rollouts into D_model
and (with an adapter) model adaptation; G policy updates per real step on mixed batches. An
algorithm without a world model skips the model block and learns on real data only.

Each evaluation appends a row to <run_dir>/metrics.csv (columns: mbpo_utils.csv_columns); the
resolved config is <run_dir>/config.yaml, the checkpoint <run_dir>/checkpoint.pt, and
<run_dir>/status.json says whether the run is running, finished or failed (sweep_status.py), and
<run_dir>/provenance.jsonl holds the command, git commit and versions of each start and resume.
"""

from __future__ import annotations

import os
import sys
import time
import warnings

import hydra
import torch
from algorithms import make_recipe
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from mbpo_config import ConfigError, validate
from mbpo_utils import (
    Cadence,
    LoopState,
    PhaseTimer,
    check_consecutive_skips,
    check_nonfinite_env_steps,
    csv_columns,
    evaluate,
    make_buffers,
    make_collector,
    make_env,
    make_wandb_logger,
    restore_run_state,
    run_state,
)
from omegaconf import DictConfig
from provenance import append_provenance, provenance_record
from run_dir import RunError, RunFiles, RunStatus, load_run_checkpoint, prepare_run_dir, recorded
from sweep_status import write_job_file
from tqdm.auto import tqdm

from torchrl_cvae.data import TRANSITION_KEYS, drop_nonfinite, rollout_length, sample_mixed
from torchrl_cvae.record import MetricsCSV
from torchrl_cvae.utils import save_checkpoint

# A launcher that runs each job in a new Python process (submitit: SLURM, or submitit_local)
# unpickles it there, importing this folder's modules by name: put the folder on their path.
_HERE = os.path.dirname(os.path.abspath(__file__))
if _HERE not in os.environ.get("PYTHONPATH", "").split(os.pathsep):
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [_HERE, os.environ.get("PYTHONPATH")]))

# tensordict 0.14 reads a deprecated dynamo flag whenever torch.compile traces a module: noise only.
warnings.filterwarnings("ignore", message=".*inline_inbuilt_nn_modules is deprecated")


def train(cfg: DictConfig) -> str:
    """Run (or resume, or with ``resume=auto`` skip a finished) ``cfg.run_dir``; returns it."""
    start = prepare_run_dir(cfg)  # refuses before any work; writes config.yaml
    if start.finished:
        print(f"{cfg.run_dir}: finished at total_frames={cfg.total_frames} already; skipped")
        return cfg.run_dir
    if cfg.threads is not None:
        torch.set_num_threads(cfg.threads)
    append_provenance(start.files.provenance, provenance_record(resumed=start.resume))
    with recorded(RunStatus(start.files, cfg)) as status:  # running, then finished or failed
        _train(cfg, start.files, start.resume, status)
    return cfg.run_dir


def _train(cfg: DictConfig, files: RunFiles, resume: bool, status: RunStatus) -> None:
    # ---------------------------------------------------------------------------- setup
    auto = "cuda" if torch.cuda.is_available() else "cpu"
    device = torch.device(auto if cfg.device == "auto" else cfg.device)
    torch.manual_seed(cfg.seed)

    # ---------------------------------------------------------------------------- build
    train_env = make_env(cfg, cfg.seed, device)
    eval_env = make_env(cfg, cfg.seed + 10_000, device)
    recipe = make_recipe(cfg, train_env, device)
    updater, policy_keys = recipe.updater, recipe.updater.metric_keys
    real_rb, model_rb = make_buffers(cfg, device)
    collector = make_collector(cfg, train_env, recipe.exploration_policy, device)
    metrics_csv = MetricsCSV(files.metrics, csv_columns(recipe))
    wandb = make_wandb_logger(cfg, files.run_dir) if cfg.logger.backend == "wandb" else None
    cadence, timer, loop = Cadence(cfg), PhaseTimer(), LoopState()
    checkpointed = dict(
        parts=recipe.stateful_parts(),
        real_rb=real_rb,
        model_rb=model_rb,
        collector=collector,
        metrics_csv=metrics_csv,
    )
    if resume:
        restore_run_state(load_run_checkpoint(files.checkpoint), loop=loop, **checkpointed)
        status.write("running", env_steps=loop.env_steps)  # where it resumed, not 0
    batch_size = cfg.policy.batch_size

    def save(*paths: str) -> None:
        """The run's state, gathered once, written to each of ``paths``."""
        with status.deferred_stop():  # a SIGTERM waits for the checkpoints to be whole
            state = run_state(loop=loop, **checkpointed)
            for path in paths:
                save_checkpoint(path, state)
            if files.checkpoint in paths:
                status.write("running", env_steps=loop.env_steps)

    # ---------------------------------------------------------------------------- loop
    bar = tqdm(
        total=cfg.total_frames,
        initial=loop.env_steps,
        disable=not cfg.progress,
        desc=f"{cfg.algorithm.name}/{cfg.task.name}",
        unit="step",
    )
    start_wall, collected = time.perf_counter() - loop.wall_time, iter(collector)
    while loop.env_steps < cfg.total_frames:
        # A SIGTERM raises where it lands; this catches one that library code swallowed.
        status.raise_if_terminated()
        # Real env steps -> real buffer (D_env); non-finite ones are dropped and counted.
        with timer("env"):
            batch = next(collected).reshape(-1)
            kept, dropped = drop_nonfinite(batch.select(*TRANSITION_KEYS))
            if len(kept):
                real_rb.extend(kept)
        loop.env_steps += batch.numel()
        done = batch["next", "done"].squeeze(-1)
        if done.any():
            loop.episode_return = batch["next", "episode_reward"][done][-1].item()
        loop.nonfinite_env_steps += dropped
        check_nonfinite_env_steps(
            loop.nonfinite_env_steps, cfg.max_nonfinite_env_steps, files.checkpoint
        )
        env_steps, epoch = loop.env_steps, cadence.epoch(loop.env_steps)

        if recipe.has_world_model and cadence.should_train_model(env_steps):
            # Model-training round on all real data.
            real = real_rb[:]
            with timer("model_train"):
                loop.model_metrics = recipe.model_trainer.train(real)
            # Branched rollouts of (at most) k steps from real start states -> model buffer.
            with timer("rollout"):
                k = rollout_length(epoch, cfg.task.rollout_schedule)
                starts = real_rb.sample(cfg.rollout.batch_size)
                imagined, rollout_metrics = recipe.rollout(
                    recipe.model_env, recipe.policy, starts, k
                )
                fake, dropped = drop_nonfinite(imagined)
                loop.nonfinite_predictions += dropped
                model_rb.extend(fake)
            loop.model_metrics |= dict(rollout_metrics, rollout_length=k)
            loop.model_rounds += 1
            # Model adaptation: simulated (s, a) features pulled towards real ones.
            if recipe.adapter is not None and cadence.should_adapt(epoch):
                with timer("adapt"):
                    simulated = model_rb[:].select("observation", "action")
                    loop.model_metrics |= recipe.adapter.adapt(
                        real, simulated, steps=cfg.adaptation.steps
                    )

        if cadence.should_update_policy(env_steps):
            # G policy updates per env step, each on an exact real_ratio mix of real and model data.
            with timer("policy"):
                for _ in range(batch.numel() * recipe.utd_ratio):
                    mixed = sample_mixed(real_rb, model_rb, batch_size, recipe.real_ratio)
                    loop.add_policy_metrics(updater.update(mixed), policy_keys)
                    check_consecutive_skips(
                        updater, cfg.max_consecutive_nonfinite, files.checkpoint
                    )
                loop.policy_updates += batch.numel() * recipe.utd_ratio
            collector.update_policy_weights_()

        if cadence.should_evaluate(env_steps):
            with timer("eval"):
                row = evaluate(
                    eval_env, recipe.policy, episodes=cfg.eval_episodes, seed=cfg.seed + 10_000
                )
            loop.wall_time = time.perf_counter() - start_wall
            row |= loop.pop_row(epoch=epoch, updater=updater, model_rb=model_rb) | timer.pop()
            with status.deferred_stop():  # the row and the count of rows together
                metrics_csv.write(row)
            if wandb is not None:
                wandb.log_metrics({k: v for k, v in row.items() if v == v}, step=env_steps)
            bar.set_postfix(
                eval_return=f"{row['eval/return_mean']:.1f}",
                epoch=epoch,
                **{f"t_{k[5:]}": f"{row[k]:.1f}s" for k in row if k.startswith("time/")},
            )
        bar.update(batch.numel())
        checkpoints = [files.checkpoint] if cadence.should_checkpoint(env_steps) else []
        if env_steps in cfg.keep_checkpoints_at:  # a copy, for figures over training time
            checkpoints.append(files.kept_checkpoint(env_steps))
        if checkpoints:
            save(*checkpoints)

    # ---------------------------------------------------------------------------- teardown
    loop.wall_time = time.perf_counter() - start_wall
    save(files.checkpoint)
    bar.close()
    collector.shutdown()
    for env in (train_env, eval_env):
        if not env.is_closed:
            env.close()
    if wandb is not None:
        wandb.experiment.finish()


@hydra.main(version_base="1.3", config_path="../configs", config_name="cvae_mbpo")
def main(cfg: DictConfig) -> None:
    # In a multirun, a run that cannot start or go on is reported and recorded (status.json,
    # job.json) and the sweep goes on; it fails at its end (sweep_status.SweepStatusCallback).
    multirun = HydraConfig.get().mode == RunMode.MULTIRUN
    try:
        cfg = validate(cfg)
    except ConfigError as err:
        if not multirun:
            sys.exit(f"config error: {err}")
        print(f"config error: {err}", file=sys.stderr)
        return write_job_file(str(cfg.get("run_dir", "?")), error=f"config error: {err}")
    if multirun:
        write_job_file(cfg.run_dir)
        if cfg.threads is None:  # runs side by side share the cores: one thread each
            cfg.threads, cfg.progress = 1, False
    try:
        run_dir = train(cfg)
    except (RunError, FloatingPointError) as err:  # says what to do; a traceback adds nothing
        if not multirun:
            sys.exit(f"error: {err}")
        print(f"error: {cfg.run_dir}: {err}", file=sys.stderr)
        return write_job_file(cfg.run_dir, error=f"error: {err}".splitlines()[0])
    print(f"results: {os.path.join(run_dir, 'metrics.csv')} (config.yaml, checkpoint.pt beside it)")


if __name__ == "__main__":
    main()
