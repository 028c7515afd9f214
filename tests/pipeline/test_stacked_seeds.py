"""Seeds stacked in one process (``seeds=[...]``): each seed's run is the run it would be alone."""

import json
import os
import random

import numpy as np
import pandas as pd
import pytest
import torch
from tests._helpers import compose_run_config, run_script
from tests.pipeline.test_run_dir import NaNObservationEvery, SimulatedKill, kill_at_call

from torchrl_cvae.pipeline import policy_phase
from torchrl_cvae.pipeline import train as cvae_mbpo
from torchrl_cvae.pipeline.config import (
    ConfigError,
    algorithm_names,
    check_lanes_agree,
    validate,
    validate_lanes,
)
from torchrl_cvae.pipeline.factories import TIME_COLUMNS
from torchrl_cvae.pipeline.policy_phase import SequentialUpdater, stacked_updater
from torchrl_cvae.pipeline.rng_stream import RNGStream
from torchrl_cvae.pipeline.run_dir import LanesFailed, RunError

# 4 epochs of 50 env steps (the first 2 random), rows and checkpoints every 50, a model round
# every 100 (as tests/pipeline/test_recipes.py).
SHORT = ("preset=smoke", "task.epoch_length=50", "eval_every=50", "total_frames=200")
SINGLE_RUN_FILES = {"metrics.csv", "config.yaml", "status.json", "provenance.jsonl", "run.log"}


def lanes_of(folder, *overrides, seeds="[0,1]", batched=False):
    """The lane configs of ``seeds`` under ``folder/seed<seed>``; by default each seed's policy
    updates in turn (``stack_updates=false``: bit for bit its single run's)."""
    run_dir = f"run_dir={folder}/seed" + "${seed}"
    stack = f"stack_updates={str(batched).lower()}"
    return validate_lanes(compose_run_config(*SHORT, f"seeds={seeds}", run_dir, stack, *overrides))


def single(run_dir, seed, *overrides):
    return validate(compose_run_config(*SHORT, f"seed={seed}", f"run_dir={run_dir}", *overrides))


def csv_without_times(run_dir):
    return pd.read_csv(os.path.join(run_dir, "metrics.csv")).drop(columns=list(TIME_COLUMNS))


def status(run_dir):
    with open(os.path.join(run_dir, "status.json")) as f:
        return json.load(f)


# ------------------------------------------------------------------------------------ config


def test_each_seed_gets_the_config_of_its_single_run(tmp_path):
    lanes = lanes_of(tmp_path, "algorithm=sac", seeds="[3,1]")
    assert [(c.seed, c.seeds, c.run_dir) for c in lanes] == [
        (3, None, f"{tmp_path}/seed3"),
        (1, None, f"{tmp_path}/seed1"),
    ]
    alone = single(f"{tmp_path}/seed1", 1, "algorithm=sac", "stack_updates=false")
    assert lanes[1] == alone  # the same config, key for key
    check_lanes_agree(lanes)
    (one,) = validate_lanes(compose_run_config(*SHORT, "seed=4"))  # no seeds: the single run
    assert one.seed == 4 and one.seeds is None


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["seeds=[]"], r"seeds=\[\] is empty: give one seed or more"),
        (["seeds=[0,2,0]"], r"seeds=\[0, 2, 0\] names \[0\] more than once"),
        (["seeds=[1,-1]"], r"seeds=\[1, -1\]: every seed must be >= 0"),
        (["seeds=[0,x]"], r"seeds\[1\]: Value 'x' .*could not be converted to Integer"),
        (["seeds=[0,1]", "logger=wandb"], r"logger=wandb with seeds=\[0, 1\]: W&B keeps one run"),
        (["seeds=[0,1]", "run_dir=out/same"], r"run_dir=out/same is the folder of more than one"),
    ],
)
def test_bad_seeds_are_config_errors(overrides, message):
    with pytest.raises(ConfigError, match=message):
        validate_lanes(compose_run_config(*SHORT, *overrides))


def test_seed_beside_seeds_on_the_command_line_is_a_conflict():
    overrides = ["seeds=[0,1]", "seed=3"]
    with pytest.raises(ConfigError, match=r"seed=3 and seeds=\[0, 1\] both given"):
        validate_lanes(compose_run_config(*SHORT, *overrides), overrides=overrides)
    # from Python, without the command line, seeds wins (docs: Seeds in one process)
    assert [c.seed for c in validate_lanes(compose_run_config(*SHORT, *overrides))] == [0, 1]


def test_lanes_that_differ_beyond_seed_and_run_dir_are_refused(tmp_path):
    a, b = single(tmp_path / "a", 0), single(tmp_path / "b", 1, "policy.lr=0.1")
    with pytest.raises(ConfigError, match=r"differ in \['policy.lr'\]: they may differ in seed"):
        cvae_mbpo.train_lanes([a, b])
    assert not (tmp_path / "a").exists()


# ----------------------------------------------------------------------- the lanes' parts


def test_rng_streams_interleaved_draw_what_each_draws_alone():
    def draw():
        return (torch.rand(3), np.random.rand(3), random.random())

    base = RNGStream.seeded(0).state
    alone = []
    for seed in (1, 2):
        stream = RNGStream.seeded(seed, base)
        with stream.active():
            alone.append([draw() for _ in range(3)])
    streams = [RNGStream.seeded(seed, base) for seed in (1, 2)]
    interleaved = [[], []]
    for _ in range(3):
        for i, stream in enumerate(streams):
            with stream.active():
                interleaved[i].append(draw())
            torch.rand(5)  # whatever runs between two blocks shifts no stream
    for got, want in zip(interleaved, alone):
        for (t1, n1, p1), (t2, n2, p2) in zip(got, want):
            assert torch.equal(t1, t2) and np.array_equal(n1, n2) and p1 == p2
    # torch_only swaps torch's generators alone (the policy phase's inner loop): NumPy's global
    # state stays whatever it was
    numpy_before = np.random.get_state()[1].copy()
    with streams[0].active(torch_only=True):
        torch.rand(2)
    assert np.array_equal(np.random.get_state()[1], numpy_before)


def test_stacked_updater_is_batched_where_one_is_registered(monkeypatch):
    class Updater:
        def update(self, batch):
            return {"skipped": 0}

    class Batched:
        def __init__(self, updaters, *, contexts):
            self.updaters, self.contexts = updaters, contexts

    updaters = [Updater(), Updater()]
    contexts = [lambda: torch.no_grad()] * 2
    assert isinstance(stacked_updater(updaters, contexts), SequentialUpdater)
    monkeypatch.setitem(policy_phase.BATCHED_UPDATERS, Updater, Batched)
    assert isinstance(stacked_updater(updaters, contexts), Batched)
    assert isinstance(stacked_updater(updaters[:1], contexts[:1]), SequentialUpdater)  # S = 1
    assert isinstance(stacked_updater(updaters, contexts, batched=False), SequentialUpdater)


# --------------------------------------------------------------------------- whole runs


def test_two_stacked_seeds_write_the_csv_and_files_of_their_single_runs(tmp_path):
    """The fast tier's case: SAC, seeds 0 and 1 in one process; seed 1 (the second lane, the
    one interleaved after another) against its run alone."""
    run_dirs = cvae_mbpo.train_lanes(lanes_of(tmp_path / "stacked", "algorithm=sac"))
    assert run_dirs == [f"{tmp_path}/stacked/seed0", f"{tmp_path}/stacked/seed1"]
    cvae_mbpo.train(single(tmp_path / "alone1", 1, "algorithm=sac"))
    alone = csv_without_times(tmp_path / "alone1")
    pd.testing.assert_frame_equal(csv_without_times(run_dirs[1]), alone)
    for seed, run_dir in enumerate(run_dirs):
        names = set(os.listdir(run_dir))
        assert SINGLE_RUN_FILES | {"checkpoint.pt"} <= names, names
        assert status(run_dir)["state"] == "finished" and status(run_dir)["seed"] == seed
        assert status(run_dir)["env_steps"] == 200
        saved = (tmp_path / "stacked" / f"seed{seed}" / "config.yaml").read_text()
        assert f"seed: {seed}\n" in saved and "seeds: null" in saved
        assert "Initialized LazyTensorStorage" in open(os.path.join(run_dir, "run.log")).read()
    assert not csv_without_times(run_dirs[0]).equals(csv_without_times(run_dirs[1]))


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", algorithm_names())
def test_each_algorithm_stacked_gives_each_seed_its_single_run_csv(tmp_path, algorithm):
    stacked = cvae_mbpo.train_lanes(lanes_of(tmp_path / "stacked", f"algorithm={algorithm}"))
    for seed, run_dir in enumerate(stacked):
        cvae_mbpo.train(single(tmp_path / f"alone{seed}", seed, f"algorithm={algorithm}"))
        pd.testing.assert_frame_equal(
            csv_without_times(run_dir), csv_without_times(tmp_path / f"alone{seed}")
        )
        assert status(run_dir)["state"] == "finished"


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["sac", "cvae_mbpo"])  # model-free, and with a world model
def test_batched_sac_updates_give_each_seed_its_single_run_to_float_rounding(
    tmp_path, monkeypatch, algorithm
):
    built, real_stacked = [], cvae_mbpo.stacked_updater

    def spy(*args, **kwargs):
        built.append(real_stacked(*args, **kwargs))
        return built[-1]

    monkeypatch.setattr(cvae_mbpo, "stacked_updater", spy)
    lanes = lanes_of(tmp_path / "stacked", f"algorithm={algorithm}", batched=True)
    stacked = cvae_mbpo.train_lanes(lanes)
    assert type(built[0]).__name__ == "StackedSACUpdater"
    for seed, run_dir in enumerate(stacked):
        cvae_mbpo.train(single(tmp_path / f"alone{seed}", seed, f"algorithm={algorithm}"))
        pd.testing.assert_frame_equal(
            csv_without_times(run_dir), csv_without_times(tmp_path / f"alone{seed}"), rtol=1e-4
        )
        state = torch.load(f"{run_dir}/checkpoint.pt", weights_only=False)["parts"]["updater"]
        assert state["optimizer"]["state"], "the batched Adam state is in each seed's checkpoint"


@pytest.mark.slow
def test_changing_one_seed_leaves_the_other_seeds_csv_unchanged(tmp_path):
    a = cvae_mbpo.train_lanes(lanes_of(tmp_path / "a", "algorithm=cvae_mbpo", seeds="[0,1]"))
    b = cvae_mbpo.train_lanes(lanes_of(tmp_path / "b", "algorithm=cvae_mbpo", seeds="[0,7]"))
    pd.testing.assert_frame_equal(csv_without_times(a[0]), csv_without_times(b[0]))
    assert not csv_without_times(a[1]).equals(csv_without_times(b[1]))
    # the lanes' episodes run apart: InvertedPendulum ends an episode when the pole falls
    ends = [torch.load(f"{d}/checkpoint.pt", weights_only=False)["carrier"] for d in a]
    assert not torch.equal(ends[0]["step_count"], ends[1]["step_count"])


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    folder = tmp_path_factory.mktemp("uninterrupted")
    return [csv_without_times(d) for d in cvae_mbpo.train_lanes(lanes_of(folder))]


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, n",
    [
        ("sample_mixed", 2 * 30 + 1),  # lane 0's update at step 130: both checkpointed at 100
        ("save_checkpoint", 4),  # at step 100, lane 0 saved, lane 1 not: they resume 50 apart
    ],
)
def test_a_stacked_run_killed_mid_way_resumes_exactly_for_every_seed(
    tmp_path, monkeypatch, uninterrupted, name, n
):
    kill_at_call(monkeypatch, name, n)
    with pytest.raises(SimulatedKill):
        cvae_mbpo.train_lanes(lanes_of(tmp_path))
    monkeypatch.undo()
    assert [status(tmp_path / f"seed{s}")["state"] for s in (0, 1)] == ["failed", "failed"]
    resumed = cvae_mbpo.train_lanes(lanes_of(tmp_path, "resume=true"))
    for run_dir, frame in zip(resumed, uninterrupted):
        pd.testing.assert_frame_equal(csv_without_times(run_dir), frame)
        assert status(run_dir)["state"] == "finished"


@pytest.mark.slow
def test_a_stacked_run_with_batched_updates_killed_mid_update_resumes_exactly(
    tmp_path, monkeypatch
):
    sac = ("algorithm=sac",)
    full = cvae_mbpo.train_lanes(lanes_of(tmp_path / "full", *sac, batched=True))
    kill_at_call(monkeypatch, "sample_mixed", 2 * 30 + 1)  # lane 0's at step 130
    with pytest.raises(SimulatedKill):
        cvae_mbpo.train_lanes(lanes_of(tmp_path / "split", *sac, batched=True))
    monkeypatch.undo()
    split = cvae_mbpo.train_lanes(lanes_of(tmp_path / "split", *sac, "resume=true", batched=True))
    for a, b in zip(full, split):
        pd.testing.assert_frame_equal(csv_without_times(a), csv_without_times(b))


@pytest.mark.slow
def test_a_nan_from_one_seeds_env_counts_and_fails_that_seed_alone(tmp_path, monkeypatch):
    real_make_env = cvae_mbpo.make_env

    def make_env(cfg, seed, device):  # seed 1's training env returns NaN every 37th step
        env = real_make_env(cfg, seed, device)
        if seed == cfg.seed == 1:
            env.insert_transform(1, NaNObservationEvery(37))
        return env

    monkeypatch.setattr(cvae_mbpo, "make_env", make_env)
    with pytest.raises(LanesFailed, match=r"1 of 2 runs failed .*seed1: FloatingPointError: "):
        cvae_mbpo.train_lanes(lanes_of(tmp_path, "algorithm=sac", "max_nonfinite_env_steps=2"))
    assert status(tmp_path / "seed1")["state"] == "failed"
    assert "returned 3 non-finite transitions" in status(tmp_path / "seed1")["error"]
    log = (tmp_path / "seed1" / "run.log").read_text()  # no console of its own: the traceback
    assert "the run failed:\nTraceback" in log and "FloatingPointError: the real env" in log
    counted = csv_without_times(tmp_path / "seed1")["train/nonfinite_env_steps"].tolist()
    assert counted == [50 // 37, 100 // 37]  # rows until the third, at step 111
    assert status(tmp_path / "seed0")["state"] == "finished"
    monkeypatch.undo()
    cvae_mbpo.train(single(tmp_path / "alone0", 0, "algorithm=sac", "max_nonfinite_env_steps=2"))
    pd.testing.assert_frame_equal(
        csv_without_times(tmp_path / "seed0"), csv_without_times(tmp_path / "alone0")
    )


@pytest.mark.slow
def test_sigterm_stops_every_seed_and_resume_auto_continues_them(tmp_path, monkeypatch):
    import signal
    import time

    cvae_mbpo.train_lanes(lanes_of(tmp_path, "algorithm=sac", "total_frames=100"))
    real_drop, calls = cvae_mbpo.drop_nonfinite, [0]

    def signalled_in_the_second_lane(*args, **kwargs):
        calls[0] += 1
        if calls[0] == 2:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(30)  # the handler interrupts this (never reached when it works)
        return real_drop(*args, **kwargs)

    monkeypatch.setattr(cvae_mbpo, "drop_nonfinite", signalled_in_the_second_lane)
    with pytest.raises(BaseException, match="stopped by SIGTERM"):
        cvae_mbpo.train_lanes(lanes_of(tmp_path, "algorithm=sac", "resume=true"))
    for seed in (0, 1):
        assert status(tmp_path / f"seed{seed}")["state"] == "failed"
        assert status(tmp_path / f"seed{seed}")["error"] == "Terminated: stopped by SIGTERM"
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    monkeypatch.undo()
    cvae_mbpo.train_lanes(lanes_of(tmp_path, "algorithm=sac", "resume=auto"))
    assert [status(tmp_path / f"seed{s}")["env_steps"] for s in (0, 1)] == [200, 200]


def test_an_exit_in_one_lane_that_library_code_turned_into_an_error_stops_every_lane(
    tmp_path, monkeypatch
):
    # submitit's requeue exit, raised in the second lane inside tensordict's to_module block
    # (tests/pipeline/test_sweep.py): the process exits as a whole; no lane fails alone.
    from tensordict import TensorDict

    net, real_drop, calls = torch.nn.Linear(1, 1), cvae_mbpo.drop_nonfinite, [0]

    def requeued_in_the_second_lane(*args, **kwargs):
        calls[0] += 1
        if calls[0] == 2:
            with TensorDict.from_module(net).to_module(net):
                raise SystemExit(144)
        return real_drop(*args, **kwargs)

    monkeypatch.setattr(cvae_mbpo, "drop_nonfinite", requeued_in_the_second_lane)
    with pytest.raises(SystemExit) as exited:
        cvae_mbpo.train_lanes(lanes_of(tmp_path, "algorithm=sac", "total_frames=100"))
    assert exited.value.code == 144
    assert [status(tmp_path / f"seed{s}")["error"] for s in (0, 1)] == ["SystemExit: 144"] * 2
    assert calls[0] == 2  # the first lane did not go on alone


@pytest.mark.slow
def test_resume_auto_skips_a_finished_seed_and_runs_the_others(tmp_path):
    cvae_mbpo.train(single(tmp_path / "seed0", 0, "algorithm=sac"))
    before = os.stat(tmp_path / "seed0" / "config.yaml").st_mtime_ns
    cvae_mbpo.train_lanes(lanes_of(tmp_path, "algorithm=sac", "resume=auto"))
    assert os.stat(tmp_path / "seed0" / "config.yaml").st_mtime_ns == before
    assert status(tmp_path / "seed1")["state"] == "finished"
    with pytest.raises(RunError, match="already holds a run"):  # a refusal stops the command
        cvae_mbpo.train_lanes(lanes_of(tmp_path, "algorithm=sac", seeds="[2,1]"))
    assert not (tmp_path / "seed2").exists()  # checked before any folder is written


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["local", "submitit_local"])  # joblib; submitit's processes
def test_a_two_cell_multirun_stacks_each_cells_seeds(tmp_path, launcher):
    done = run_script(
        "cvae_mbpo.py",
        "-m",
        f"hydra/launcher={launcher}",
        *SHORT,
        "algorithm=sac,ddpg",
        "seeds=[0,1]",
        f"run_dir={tmp_path}/runs/" + "${algorithm.name}/seed${seed}",
        f"hydra.sweep.dir={tmp_path}/sweep",
        "resume=auto",
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "4 finished" in done.stdout  # the sweep's table: one row per seed
    for algorithm in ("sac", "ddpg"):
        for seed in (0, 1):
            run = tmp_path / "runs" / algorithm / f"seed{seed}"
            assert status(run)["state"] == "finished" and status(run)["seed"] == seed
            assert len(pd.read_csv(run / "metrics.csv")) == 4
            assert "threads: 1" in (run / "config.yaml").read_text()
    conflict = run_script("cvae_mbpo.py", *SHORT, "seeds=[0,1]", "seed=2", f"run_dir={tmp_path}/x")
    assert conflict.returncode == 1 and "both given" in conflict.stderr
