"""Model-based RL with a CVAE world model, and its baselines, through one loop (docs: Method).

    torchrl-cvae-train                                  # CVAE-MBPO, InvertedPendulum, 150 steps
    torchrl-cvae-train task=hopper seed=1               # any task of conf/task
    torchrl-cvae-train algorithm=mbpo                   # cvae_mbpo | cvae_no_adapt | mbpo |
                                                        #   ampo | sac | ddpg
    torchrl-cvae-train preset=smoke                     # under a minute on 2 CPU cores
    torchrl-cvae-train resume=true                      # continue the run in run_dir
    torchrl-cvae-train 'seeds=[0,1,2]'                  # three seeds' runs in one process
    torchrl-cvae-train -m seed=0,1,2 algorithm=cvae_mbpo,sac \\
        hydra/launcher=local resume=auto                # a sweep, 2 runs at a time;
                                                        #   re-launched, it skips what finished

``python sota_scripts/cvae_mbpo.py`` and ``python -m torchrl_cvae.pipeline`` are the same command.

The loop is MBPO's (Janner et al. 2019, Algorithm 2), which the paper's Algorithm 1 follows: real
steps into D_env; every ``model_train_freq`` steps a model round, branched rollouts into D_model
and (with an adapter) model adaptation; G policy updates per real step on mixed batches. An
algorithm without a world model skips the model block and learns on real data only.

With ``seeds=[...]`` the runs of several seeds go through the same loop in one process, one
lane each (:mod:`.lane`; a single run is one lane), each with the files of its single run.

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
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

import torch
from omegaconf import DictConfig
from tqdm.auto import tqdm

from torchrl_cvae.data import TRANSITION_KEYS, drop_nonfinite, rollout_length, sample_mixed
from torchrl_cvae.pipeline.config import ConfigError, check_lanes_agree, validate_lanes
from torchrl_cvae.pipeline.factories import (
    csv_columns,
    evaluate,
    make_buffers,
    make_collector,
    make_env,
    make_wandb_logger,
)
from torchrl_cvae.pipeline.lane import Lane, running, running_lanes
from torchrl_cvae.pipeline.loop_state import Cadence, restore_run_state, run_state
from torchrl_cvae.pipeline.policy_phase import lane_updater_state, stacked_updater
from torchrl_cvae.pipeline.provenance import append_provenance, provenance_record
from torchrl_cvae.pipeline.recipes import make_recipe
from torchrl_cvae.pipeline.rng_stream import RNGStream
from torchrl_cvae.pipeline.run_dir import LanesFailed, RunError, check_run_dir, write_start
from torchrl_cvae.pipeline.run_guard import RunGuard
from torchrl_cvae.record import MetricsCSV
from torchrl_cvae.utils import autocast, get_rng_state, warn_if_emulated

# tensordict 0.14 reads a deprecated dynamo flag whenever torch.compile traces a module: noise only.
warnings.filterwarnings("ignore", message=".*inline_inbuilt_nn_modules is deprecated")


def train(cfg: DictConfig) -> str:
    """Run (or resume, or with ``resume=auto`` skip a finished) ``cfg.run_dir``; returns it.

    ``cfg`` is a validated config (:func:`~torchrl_cvae.pipeline.config.validate`). A run that
    cannot start or go on raises :class:`~torchrl_cvae.pipeline.run_dir.RunError` before it
    writes anything.
    """
    return train_lanes([cfg])[0]


def train_lanes(cfgs: Sequence[DictConfig]) -> list[str]:
    """The runs of ``cfgs`` stacked in one process, one lane each, in lockstep; returns their
    run folders. ``cfgs`` differ only in ``seed`` and ``run_dir``
    (:func:`~torchrl_cvae.pipeline.config.validate_lanes` of ``seeds=[...]``).

    Each run writes what a single run writes, to its own folder. A folder that cannot be used
    refuses the whole command before any work (:class:`~.run_dir.RunError`). A run that fails
    stops alone, recorded in its ``status.json``, and the others go on; then one run's error is
    raised as it is, several runs' as :class:`~.run_dir.LanesFailed`.
    """
    check_lanes_agree(cfgs)
    checked = [check_run_dir(cfg) for cfg in cfgs]  # every folder, before any work or write
    starts = [write_start(cfg, start) for cfg, start in zip(cfgs, checked)]  # config.yaml
    todo = []
    for cfg, start in zip(cfgs, starts):
        if start.finished:
            print(f"{cfg.run_dir}: finished at total_frames={cfg.total_frames} already; skipped")
        else:
            todo.append((cfg, start))
    if not todo:
        return [cfg.run_dir for cfg in cfgs]
    if cfgs[0].threads is not None:
        torch.set_num_threads(cfgs[0].threads)
    base = get_rng_state()  # Python's and NumPy's as a run in a process of its own finds them
    lanes = []
    for cfg, start in todo:
        append_provenance(start.files.provenance, provenance_record(resumed=start.resume))
        lanes.append(Lane(cfg, start, RunGuard(start.files, cfg), RNGStream.seeded(cfg.seed, base)))
    with running_lanes(lanes):  # status.json running, then finished or failed; run.log
        run_loop(lanes)
    failed = [lane for lane in lanes if lane.stage == "failed"]
    if len(lanes) == 1 and failed:
        raise failed[0].error
    if failed:
        raise LanesFailed(
            f"{len(failed)} of {len(lanes)} runs failed (each one's status.json says why): "
            + "; ".join(f"{lane.cfg.run_dir}: {_first_line(lane.error)}" for lane in failed)
        ) from failed[0].error
    return [cfg.run_dir for cfg in cfgs]


def build_lane(lane: Lane, device: torch.device) -> None:
    """One lane's parts, built as a single run builds them, in the lane's context: its random
    stream starts as ``torch.manual_seed(seed)`` leaves it (:meth:`.RNGStream.seeded`)."""
    cfg, files = lane.cfg, lane.start.files
    lane.train_env = make_env(cfg, cfg.seed, device)
    lane.eval_env = make_env(cfg, cfg.seed + 10_000, device)
    lane.recipe = recipe = make_recipe(cfg, lane.train_env, device)
    lane.real_rb, lane.model_rb = make_buffers(cfg, device)
    recipe.attach_real_buffer(lane.real_rb)  # the world model's start states
    lane.collector = make_collector(cfg, lane.train_env, recipe.exploration_policy, device)
    lane.metrics_csv = MetricsCSV(files.metrics, csv_columns(recipe))
    if cfg.logger.backend == "wandb":
        lane.wandb = make_wandb_logger(cfg, files.run_dir)
    lane.checkpointed = dict(
        parts=recipe.stateful_parts(),
        real_rb=lane.real_rb,
        model_rb=lane.model_rb,
        collector=lane.collector,
        metrics_csv=lane.metrics_csv,
    )
    if lane.start.checkpoint is not None:
        restore_run_state(lane.start.checkpoint, loop=lane.loop, **lane.checkpointed)
        lane.guard.status.write("running", env_steps=lane.loop.env_steps)  # where it resumed
    lane.collected = iter(lane.collector)


def run_loop(lanes: Sequence[Lane]) -> None:
    """The training loop of the ``lanes`` (one per seed; a single run is one lane), each from
    its start (fresh, or a loaded checkpoint). Each phase runs for every lane in turn, in the
    lane's context (its random stream); the policy updates go through one stacked updater."""
    # ---------------------------------------------------------------------------- setup
    cfg = lanes[0].cfg  # what the lanes share: everything but seed and run_dir
    auto = "cuda" if torch.cuda.is_available() else "cpu"
    device = torch.device(auto if cfg.device == "auto" else cfg.device)
    cadence = Cadence(cfg)
    warn_if_emulated(cfg.precision, device)
    precision = lambda: autocast(cfg.precision, device)  # noqa: E731  (fp32: nothing)
    batch_size = cfg.policy.batch_size

    # ---------------------------------------------------------------------------- build
    for lane in running(lanes):
        with lane.context():
            build_lane(lane, device)
    learners = list(running(lanes))
    updater = stacked_updater(
        [lane.recipe.updater for lane in learners],
        [lambda lane=lane: lane.context(torch_only=True) for lane in learners],
        batched=cfg.stack_updates,
        compile=cfg.compile,
    )
    for i, lane in enumerate(learners):  # a batched updater holds the optimiser states
        lane.checkpointed["parts"]["updater"] = lane_updater_state(updater, i, lane.recipe.updater)

    # ---------------------------------------------------------------------------- loop
    bar = tqdm(
        total=sum(lane.cfg.total_frames for lane in learners),
        initial=sum(lane.loop.env_steps for lane in learners),
        disable=not cfg.progress,
        desc=f"{cfg.algorithm.name}/{cfg.task.name}" + _seeds_label(learners),
        unit="step",
    )
    for lane in learners:
        lane.start_wall = time.perf_counter() - lane.loop.wall_time
    while stepping := [lane for lane in running(learners) if not lane.done]:
        for lane in running(stepping):
            with lane.context():
                lane.guard.check_stop()
                # Real env steps -> real buffer (D_env); non-finite ones are dropped and counted.
                with lane.timer("env"):
                    lane.batch = batch = next(lane.collected).reshape(-1)
                    kept, dropped = drop_nonfinite(batch.select(*TRANSITION_KEYS))
                    if len(kept):
                        lane.real_rb.extend(kept)
                loop = lane.loop
                loop.env_steps += batch.numel()
                done = batch["next", "done"].squeeze(-1)
                if done.any():
                    loop.episode_return = batch["next", "episode_reward"][done][-1].item()
                loop.nonfinite_env_steps += dropped
                lane.guard.check_env_steps(nonfinite=loop.nonfinite_env_steps)
                lane.updates_due = batch.numel() * lane.recipe.utd_ratio

        for lane in running(stepping):
            recipe, loop = lane.recipe, lane.loop
            env_steps, epoch = loop.env_steps, cadence.epoch(loop.env_steps)
            if recipe.has_world_model and cadence.should_train_model(env_steps):
                with lane.context():
                    # Model-training round on all real data.
                    real = lane.real_rb[:]
                    with lane.timer("model_train"), precision():
                        loop.model_metrics = recipe.model_trainer.train(real)
                    # Branched rollouts of (at most) k steps from real start states -> D_model.
                    with lane.timer("rollout"), precision():
                        k = rollout_length(epoch, cfg.task.rollout_schedule)
                        starts = recipe.model_env.sample_start_states(cfg.rollout.batch_size)
                        imagined, rollout_metrics = recipe.rollout(
                            recipe.model_env, recipe.policy, starts, k
                        )
                        fake, dropped = drop_nonfinite(imagined)
                        loop.nonfinite_predictions += dropped
                        if len(fake):  # a gate may keep nothing; a fresh buffer takes no 0 rows
                            lane.model_rb.extend(fake)
                    loop.model_metrics |= dict(rollout_metrics, rollout_length=k)
                    loop.model_rounds += 1
                    # Model adaptation: simulated (s, a) features pulled towards real ones
                    # (none yet if every rollout so far was gated away).
                    if (
                        recipe.adapter is not None
                        and cadence.should_adapt(epoch)
                        and len(lane.model_rb)
                    ):
                        with lane.timer("adapt"), precision():
                            simulated = lane.model_rb[:].select("observation", "action")
                            loop.model_metrics |= recipe.adapter.adapt(
                                real, simulated, steps=cfg.adaptation.steps
                            )

        # G policy updates per env step, each on an exact real_ratio mix of real and model data;
        # one update step of every learning lane at a time, through the stacked updater.
        learning = [l for l in running(stepping) if cadence.should_update_policy(l.loop.env_steps)]
        with _shared_timer(learning, "policy"), precision():
            for step in range(max((lane.updates_due for lane in learning), default=0)):
                batches = [None] * len(learners)
                for i, lane in enumerate(learners):
                    if lane in learning and lane.running and step < lane.updates_due:
                        with lane.context(torch_only=True):
                            batches[i] = sample_mixed(
                                lane.real_rb, lane.model_rb, batch_size, lane.recipe.real_ratio
                            )
                active = [b is not None and lane.running for b, lane in zip(batches, learners)]
                for lane, out in zip(learners, updater.update(batches, active)):
                    if out is not None:
                        with lane.context(torch_only=True):
                            lane.loop.add_policy_metrics(out, lane.recipe.updater.metric_keys)
                            lane.guard.check_updates(lane.recipe.updater)
        for lane in running(learning):
            with lane.context():
                lane.loop.policy_updates += lane.updates_due
                lane.collector.update_policy_weights_()

        for lane in running(stepping):
            loop, files = lane.loop, lane.start.files
            env_steps, epoch = loop.env_steps, cadence.epoch(loop.env_steps)
            with lane.context():
                if cadence.should_evaluate(env_steps):
                    with lane.timer("eval"):
                        row = evaluate(
                            lane.eval_env,
                            lane.recipe.policy,
                            episodes=cfg.eval_episodes,
                            seed=lane.cfg.seed + 10_000,
                        )
                    loop.wall_time = time.perf_counter() - lane.start_wall
                    row |= loop.pop_row(
                        epoch=epoch, updater=lane.recipe.updater, model_rb=lane.model_rb
                    )
                    row |= lane.timer.pop()
                    lane.guard.write_row(lane.metrics_csv, row)  # the row and its count together
                    if lane.wandb is not None:
                        finite = {k: v for k, v in row.items() if v == v}
                        lane.wandb.log_metrics(finite, step=env_steps)
                    bar.set_postfix(
                        eval_return=f"{row['eval/return_mean']:.1f}",
                        epoch=epoch,
                        **{f"t_{k[5:]}": f"{row[k]:.1f}s" for k in row if k.startswith("time/")},
                    )
                checkpoints = [files.checkpoint] if cadence.should_checkpoint(env_steps) else []
                if env_steps in cfg.keep_checkpoints_at:  # a copy, for figures over training time
                    checkpoints.append(files.kept_checkpoint(env_steps))
                lane.guard.save(_state_of(lane), checkpoints, env_steps)
            bar.update(lane.batch.numel())

    # ---------------------------------------------------------------------------- teardown
    bar.close()
    for lane in running(learners):
        with lane.context():
            lane.loop.wall_time = time.perf_counter() - lane.start_wall
            lane.guard.save(_state_of(lane), [lane.start.files.checkpoint], lane.loop.env_steps)
            lane.collector.shutdown()
            for env in (lane.train_env, lane.eval_env):
                if not env.is_closed:
                    env.close()
            if lane.wandb is not None:
                lane.wandb.experiment.finish()
        if lane.running:
            lane.finish()


def _state_of(lane: Lane) -> Callable[[], dict]:
    # What a checkpoint of the lane holds, gathered when it is written (RunGuard.save).
    return lambda: run_state(loop=lane.loop, **lane.checkpointed)


@contextmanager
def _shared_timer(lanes: Sequence[Lane], phase: str) -> Iterator[None]:
    # A phase that runs for several lanes at once: each lane's timer gets an equal share.
    start = time.perf_counter()
    try:
        yield
    finally:
        for lane in lanes:
            lane.timer.add(phase, (time.perf_counter() - start) / len(lanes))


def _seeds_label(lanes: Sequence[Lane]) -> str:
    return f" seeds {[lane.cfg.seed for lane in lanes]}" if len(lanes) > 1 else ""


def _first_line(err: BaseException | None) -> str:
    return f"{type(err).__name__}: {err}".splitlines()[0]


def _main(cfg: DictConfig) -> None:
    # In a multirun, a run that cannot start or go on is reported and recorded (status.json,
    # job.json) and the sweep goes on; it fails at its end (sweep_status.SweepStatusCallback).
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    from torchrl_cvae.pipeline.sweep_status import write_job_file

    hydra_cfg = HydraConfig.get()
    multirun = hydra_cfg.mode == RunMode.MULTIRUN
    try:
        cfgs = validate_lanes(
            cfg,
            algorithm_choice=hydra_cfg.runtime.choices.get("algorithm"),
            overrides=list(hydra_cfg.overrides.task),
        )
    except ConfigError as err:
        if not multirun:
            sys.exit(f"config error: {err}")
        print(f"config error: {err}", file=sys.stderr)
        return write_job_file(str(cfg.get("run_dir", "?")), error=f"config error: {err}")
    run_dirs = [lane.run_dir for lane in cfgs]
    if multirun:
        write_job_file(run_dirs)
        for lane in cfgs:
            if lane.threads is None:  # runs side by side share the cores: one thread each
                lane.threads, lane.progress = 1, False
    try:
        train_lanes(cfgs)
    except LanesFailed as err:  # each failed run's status.json says why; the others finished
        if not multirun:
            sys.exit(f"error: {err}")
        print(f"error: {err}", file=sys.stderr)
        return
    except (RunError, FloatingPointError) as err:  # says what to do; a traceback adds nothing
        if not multirun:
            sys.exit(f"error: {err}")
        print(f"error: {', '.join(run_dirs)}: {err}", file=sys.stderr)
        return write_job_file(run_dirs, error=f"error: {err}".splitlines()[0])
    for run_dir in run_dirs:
        metrics = os.path.join(run_dir, "metrics.csv")
        print(f"results: {metrics} (config.yaml, checkpoint.pt beside it)")


def main() -> None:
    """The command line: Hydra overrides of the package's config ``conf/cvae_mbpo.yaml``."""
    try:
        import hydra
    except ImportError:  # the library installs without the pipeline's extra
        sys.exit('the training pipeline needs Hydra: pip install "torchrl_cvae[pipeline]"')
    hydra.main(version_base="1.3", config_path="conf", config_name="cvae_mbpo")(_main)()


if __name__ == "__main__":
    main()
