"""Model-based RL with a CVAE world model, and its baselines, through one loop (docs: Method).

    torchrl-cvae-train                                  # CVAE-MBPO, InvertedPendulum, 150 steps
    torchrl-cvae-train task=hopper seed=1               # any task of conf/task
    torchrl-cvae-train algorithm=mbpo                   # cvae_mbpo | cvae_no_adapt | mbpo |
                                                        #   ampo | sac | ddpg
    torchrl-cvae-train preset=smoke                     # under a minute on 2 CPU cores
    torchrl-cvae-train resume=true                      # continue the run in run_dir
    torchrl-cvae-train -m seed=0,1,2 algorithm=cvae_mbpo,sac \\
        hydra/launcher=local resume=auto                # a sweep, 2 runs at a time;
                                                        #   re-launched, it skips what finished

``python sota_scripts/cvae_mbpo.py`` and ``python -m torchrl_cvae.pipeline`` are the same command.

The loop is MBPO's (Janner et al. 2019, Algorithm 2), which the paper's Algorithm 1 follows: real
steps into D_env; every ``model_train_freq`` steps a model round, branched rollouts into D_model
and (with an adapter) model adaptation; G policy updates per real step on mixed batches. An
algorithm without a world model skips the model block and learns on real data only.

Each evaluation appends a row to <run_dir>/metrics.csv (columns: :func:`.factories.csv_columns`);
the resolved config is <run_dir>/config.yaml, the checkpoint <run_dir>/checkpoint.pt;
<run_dir>/status.json says whether the run is running, finished or failed, <run_dir>/provenance.jsonl
holds the command, git commit and versions of each start and resume, and <run_dir>/run.log the
library's log lines.
"""

from __future__ import annotations

import os
import sys
import time
import warnings

import torch
from omegaconf import DictConfig
from tqdm.auto import tqdm

from torchrl_cvae.data import TRANSITION_KEYS, drop_nonfinite, rollout_length, sample_mixed
from torchrl_cvae.pipeline.config import ConfigError, validate
from torchrl_cvae.pipeline.factories import (
    csv_columns,
    evaluate,
    make_buffers,
    make_collector,
    make_env,
    make_wandb_logger,
)
from torchrl_cvae.pipeline.loop_state import (
    Cadence,
    LoopState,
    PhaseTimer,
    restore_run_state,
    run_state,
)
from torchrl_cvae.pipeline.provenance import append_provenance, provenance_record
from torchrl_cvae.pipeline.recipes import make_recipe
from torchrl_cvae.pipeline.run_dir import RunError, RunStart, prepare_run_dir
from torchrl_cvae.pipeline.run_guard import RunGuard
from torchrl_cvae.record import MetricsCSV
from torchrl_cvae.utils import autocast

# tensordict 0.14 reads a deprecated dynamo flag whenever torch.compile traces a module: noise only.
warnings.filterwarnings("ignore", message=".*inline_inbuilt_nn_modules is deprecated")


def train(cfg: DictConfig) -> str:
    """Run (or resume, or with ``resume=auto`` skip a finished) ``cfg.run_dir``; returns it.

    ``cfg`` is a validated config (:func:`~torchrl_cvae.pipeline.config.validate`). A run that
    cannot start or go on raises :class:`~torchrl_cvae.pipeline.run_dir.RunError` before it
    writes anything.
    """
    start = prepare_run_dir(cfg)  # refuses before any work; writes config.yaml
    if start.finished:
        print(f"{cfg.run_dir}: finished at total_frames={cfg.total_frames} already; skipped")
        return cfg.run_dir
    if cfg.threads is not None:
        torch.set_num_threads(cfg.threads)
    append_provenance(start.files.provenance, provenance_record(resumed=start.resume))
    guard = RunGuard(start.files, cfg)
    with guard.running():  # status.json running, then finished or failed; run.log
        run_loop(cfg, start, guard)
    return cfg.run_dir


def run_loop(cfg: DictConfig, start: RunStart, guard: RunGuard) -> None:
    """The training loop of one run, from ``start`` (fresh, or a loaded checkpoint)."""
    # ---------------------------------------------------------------------------- setup
    auto = "cuda" if torch.cuda.is_available() else "cpu"
    device = torch.device(auto if cfg.device == "auto" else cfg.device)
    torch.manual_seed(cfg.seed)
    files = start.files

    # ---------------------------------------------------------------------------- build
    train_env = make_env(cfg, cfg.seed, device)
    eval_env = make_env(cfg, cfg.seed + 10_000, device)
    recipe = make_recipe(cfg, train_env, device)
    updater, policy_keys = recipe.updater, recipe.updater.metric_keys
    real_rb, model_rb = make_buffers(cfg, device)
    recipe.attach_real_buffer(real_rb)  # the world model's start states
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
    if start.checkpoint is not None:
        restore_run_state(start.checkpoint, loop=loop, **checkpointed)
        guard.status.write("running", env_steps=loop.env_steps)  # where it resumed, not 0
    state = lambda: run_state(loop=loop, **checkpointed)  # noqa: E731
    precision = lambda: autocast(cfg.precision, device)  # noqa: E731  (fp32: nothing)
    batch_size = cfg.policy.batch_size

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
        guard.check_stop()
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
        guard.check_env_steps(nonfinite=loop.nonfinite_env_steps)
        env_steps, epoch = loop.env_steps, cadence.epoch(loop.env_steps)

        if recipe.has_world_model and cadence.should_train_model(env_steps):
            # Model-training round on all real data.
            real = real_rb[:]
            with timer("model_train"), precision():
                loop.model_metrics = recipe.model_trainer.train(real)
            # Branched rollouts of (at most) k steps from real start states -> model buffer.
            with timer("rollout"), precision():
                k = rollout_length(epoch, cfg.task.rollout_schedule)
                starts = recipe.model_env.sample_start_states(cfg.rollout.batch_size)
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
                with timer("adapt"), precision():
                    simulated = model_rb[:].select("observation", "action")
                    loop.model_metrics |= recipe.adapter.adapt(
                        real, simulated, steps=cfg.adaptation.steps
                    )

        if cadence.should_update_policy(env_steps):
            # G policy updates per env step, each on an exact real_ratio mix of real and model data.
            with timer("policy"), precision():
                for _ in range(batch.numel() * recipe.utd_ratio):
                    mixed = sample_mixed(real_rb, model_rb, batch_size, recipe.real_ratio)
                    loop.add_policy_metrics(updater.update(mixed), policy_keys)
                    guard.check_updates(updater)
                loop.policy_updates += batch.numel() * recipe.utd_ratio
            collector.update_policy_weights_()

        if cadence.should_evaluate(env_steps):
            with timer("eval"):
                row = evaluate(
                    eval_env, recipe.policy, episodes=cfg.eval_episodes, seed=cfg.seed + 10_000
                )
            loop.wall_time = time.perf_counter() - start_wall
            row |= loop.pop_row(epoch=epoch, updater=updater, model_rb=model_rb) | timer.pop()
            guard.write_row(metrics_csv, row)  # the row and the count of rows together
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
        guard.save(state, checkpoints, env_steps)

    # ---------------------------------------------------------------------------- teardown
    loop.wall_time = time.perf_counter() - start_wall
    guard.save(state, [files.checkpoint], loop.env_steps)
    bar.close()
    collector.shutdown()
    for env in (train_env, eval_env):
        if not env.is_closed:
            env.close()
    if wandb is not None:
        wandb.experiment.finish()


def _main(cfg: DictConfig) -> None:
    # In a multirun, a run that cannot start or go on is reported and recorded (status.json,
    # job.json) and the sweep goes on; it fails at its end (sweep_status.SweepStatusCallback).
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    from torchrl_cvae.pipeline.sweep_status import write_job_file

    hydra_cfg = HydraConfig.get()
    multirun = hydra_cfg.mode == RunMode.MULTIRUN
    try:
        cfg = validate(cfg, algorithm_choice=hydra_cfg.runtime.choices.get("algorithm"))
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


def main() -> None:
    """The command line: Hydra overrides of the package's config ``conf/cvae_mbpo.yaml``."""
    try:
        import hydra
    except ImportError:  # the library installs without the pipeline's extra
        sys.exit('the training pipeline needs Hydra: pip install "torchrl_cvae[pipeline]"')
    hydra.main(version_base="1.3", config_path="conf", config_name="cvae_mbpo")(_main)()


if __name__ == "__main__":
    main()
