"""Sweeps: multiruns through joblib and submitit, status files, resume=auto, the sweep's table."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from tests._helpers import compose_run_config, run_script

ROOT = Path(__file__).resolve().parents[2]

from torchrl_cvae.pipeline import train as cvae_mbpo
from torchrl_cvae.pipeline import sweep_status
from torchrl_cvae.pipeline.config import ConfigError, validate
from torchrl_cvae.pipeline.run_dir import RunError, RunFiles

# The shortest real run: model-free SAC, 2 rows.
TINY = ("preset=smoke", "algorithm=sac", "total_frames=200")


def cfg_of(run_dir, *overrides):
    return validate(compose_run_config(*TINY, f"run_dir={run_dir}", *overrides))


def multirun(tmp_path, launcher, *overrides):
    return run_script(
        "cvae_mbpo.py",
        "-m",
        f"hydra/launcher={launcher}",
        *TINY,
        f"run_dir={tmp_path}/runs/" + "${algorithm.name}/seed${seed}",
        f"hydra.sweep.dir={tmp_path}/sweep",
        "resume=auto",
        *overrides,
    )


def status(run_dir):
    with open(RunFiles(str(run_dir)).status) as f:
        return json.load(f)


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["local", "submitit_local"])  # joblib; submitit's processes
def test_a_two_run_multirun_finishes_both_and_a_relaunch_skips_them(tmp_path, launcher):
    done = multirun(tmp_path, launcher, "seed=0,1")
    assert done.returncode == 0, done.stderr[-3000:]
    for seed in (0, 1):
        run = tmp_path / "runs" / "sac" / f"seed{seed}"
        assert status(run)["state"] == "finished" and status(run)["env_steps"] == 200
        assert status(run)["seed"] == seed
        assert (run / "metrics.csv").read_text().count("\n") == 3  # header + 2 rows
    assert "2 finished" in done.stdout  # the table printed at the end of the sweep
    saved = (tmp_path / "runs" / "sac" / "seed0" / "config.yaml").read_text()
    assert "threads: 1" in saved and "progress: false" in saved  # side by side: 1 thread each
    updated = [status(tmp_path / "runs" / "sac" / f"seed{s}")["updated"] for s in (0, 1)]
    again = multirun(tmp_path, launcher, "seed=0,1")  # (submitit's jobs print to its logs)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "2 finished" in again.stdout
    assert [status(tmp_path / "runs" / "sac" / f"seed{s}")["updated"] for s in (0, 1)] == updated


@pytest.mark.slow
def test_a_failed_run_does_not_stop_the_sweep_which_then_fails(tmp_path):
    done = multirun(tmp_path, "local", "seed=0,1", "task.init_random_frames=100,105")  # 2 bad
    assert done.returncode == 1
    assert "2 failed, 2 finished" in done.stdout
    assert "task.init_random_frames=105 must be a multiple of frames_per_batch=10" in done.stdout
    assert "Traceback" not in done.stderr
    # A finished run's folder with another config: refused, and shown as failed in the table.
    again = multirun(tmp_path, "local", "seed=0", "task.init_random_frames=100", "policy.lr=0.1")
    assert again.returncode == 1
    assert "1 failed" in again.stdout and "error: resume: the config differs" in again.stdout


def test_resume_auto_starts_resumes_and_skips(tmp_path):
    run = tmp_path / "run"
    cvae_mbpo.train(cfg_of(run, "resume=auto", "total_frames=100"))  # absent: a fresh start
    assert status(run)["state"] == "finished" and status(run)["env_steps"] == 100
    cvae_mbpo.train(cfg_of(run, "resume=auto"))  # finished at 100 < 200: resumed to 200
    assert status(run)["env_steps"] == 200
    assert (run / "metrics.csv").read_text().count("\n") == 3
    before = os.stat(run / "config.yaml").st_mtime_ns
    cvae_mbpo.train(cfg_of(run, "resume=auto"))  # finished at 200: nothing is done or written
    assert os.stat(run / "config.yaml").st_mtime_ns == before
    with pytest.raises(RunError, match="the config differs"):
        cvae_mbpo.train(cfg_of(run, "resume=auto", "policy.lr=0.1"))


def test_a_resumed_run_reports_the_step_it_resumed_from(tmp_path, monkeypatch):
    run = tmp_path / "run"
    cvae_mbpo.train(cfg_of(run, "total_frames=100"))

    def stop(*args, **kwargs):  # the resumed run's first real step
        raise RuntimeError("stopped")

    monkeypatch.setattr(cvae_mbpo, "drop_nonfinite", stop)
    with pytest.raises(RuntimeError, match="stopped"):
        cvae_mbpo.train(cfg_of(run, "resume=true"))
    assert status(run)["env_steps"] == 100  # not 0 until its next checkpoint


def test_resume_auto_starts_over_a_run_killed_before_its_first_checkpoint(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "metrics.csv").write_text("env_steps\n")  # no checkpoint: nothing to resume
    (run / "status.json").write_text('{"state": "running"}')
    cvae_mbpo.train(cfg_of(run, "resume=auto"))
    assert status(run)["state"] == "finished"
    assert (run / "metrics.csv").read_text().count("\n") == 3


def test_a_run_that_raises_is_recorded_as_failed_with_its_error(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise ValueError("simulator exploded\nsecond line")

    monkeypatch.setattr(cvae_mbpo, "evaluate", broken)
    with pytest.raises(ValueError):
        cvae_mbpo.train(cfg_of(tmp_path / "run"))
    assert status(tmp_path / "run")["state"] == "failed"
    assert status(tmp_path / "run")["error"] == "ValueError: simulator exploded"


def test_bad_resume_and_threads_values_are_config_errors():
    with pytest.raises(ConfigError, match="resume='sometimes' is not allowed"):
        validate(compose_run_config(*TINY, "resume=sometimes"))
    with pytest.raises(ConfigError, match="threads=0 must be >= 1"):
        validate(compose_run_config(*TINY, "threads=0"))


def write_status(run_dir, **fields):
    os.makedirs(run_dir, exist_ok=True)
    with open(os.path.join(run_dir, "status.json"), "w") as f:
        json.dump(fields, f)


def test_the_table_tells_finished_failed_killed_and_live_runs(tmp_path):
    import socket

    host = socket.gethostname()
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()  # a pid that no longer runs
    base = dict(algorithm="sac", task="reacher", total_frames=300, host=host)
    write_status(tmp_path / "a", state="finished", env_steps=300, seed=0, pid=1, **base)
    write_status(tmp_path / "b", state="failed", env_steps=100, seed=1, pid=1, error="E: x", **base)
    write_status(tmp_path / "c", state="running", env_steps=100, seed=2, pid=gone.pid, **base)
    write_status(tmp_path / "d", state="running", env_steps=0, seed=3, pid=os.getpid(), **base)
    (tmp_path / "d" / "metrics.csv").write_text(
        "env_steps,eval/return_mean\n100,-12.5\n200,-7.25\n"
    )
    rows = sweep_status.rows_of(str(tmp_path))
    assert [r.state for r in rows] == ["finished", "failed", "killed", "running"]
    assert (rows[3].env_steps, rows[3].eval_return) == (200, -7.25)  # the CSV is newer
    table = sweep_status.format_table(rows)
    assert "200/300" in table and "E: x" in table
    assert table.splitlines()[-1] == "1 failed, 1 finished, 1 killed, 1 running"


def test_the_status_command_prints_the_table(tmp_path, capsys):
    write_status(tmp_path / "r", state="finished", env_steps=5, seed=0, total_frames=5)
    done = run_script("torchrl_cvae.pipeline.sweep_status", tmp_path)
    assert done.returncode == 0, done.stderr
    assert "finished" in done.stdout and done.stdout.strip().endswith("1 finished")
    sweep_status.main([str(tmp_path / "none")])
    assert "no runs found" in capsys.readouterr().out


def test_sigterm_stops_the_run_in_the_middle_of_a_phase(tmp_path, monkeypatch):
    """Not at the loop's next turn: a cluster's SIGKILL follows its SIGTERM within seconds, and a
    model-training round can take minutes."""
    import signal
    import time

    run, after_the_signal = tmp_path / "run", []
    cvae_mbpo.train(cfg_of(run, "total_frames=100"))

    def signalled_mid_phase(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(30)  # a long phase; the handler interrupts it (never reached when it works)
        after_the_signal.append(True)

    monkeypatch.setattr(cvae_mbpo, "drop_nonfinite", signalled_mid_phase)
    with pytest.raises(BaseException, match="stopped by SIGTERM"):
        cvae_mbpo.train(cfg_of(run, "resume=true"))
    assert after_the_signal == []
    assert status(run)["state"] == "failed" and status(run)["env_steps"] == 100
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the handler is gone again
    monkeypatch.undo()
    cvae_mbpo.train(cfg_of(run, "resume=auto"))
    assert status(run)["state"] == "finished" and status(run)["env_steps"] == 200


def test_an_exit_that_library_code_turned_into_an_error_still_exits(tmp_path, monkeypatch):
    """submitit's SIGUSR2 handler requeues a job by raising SystemExit wherever the run is; inside
    ``with params.to_module(net):`` (TorchRL's SAC loss) tensordict's exit turns it into
    ``RuntimeError: Converting a tensordict to boolean value``, which must not end the job as a
    failed run instead of a requeued one."""
    import torch
    from tensordict import TensorDict

    run = tmp_path / "run"
    cvae_mbpo.train(cfg_of(run, "total_frames=100"))
    net = torch.nn.Linear(1, 1)

    def requeued_inside_a_loss(*args, **kwargs):
        with TensorDict.from_module(net).to_module(net):
            raise SystemExit(144)  # submitit's local requeue code

    monkeypatch.setattr(cvae_mbpo, "drop_nonfinite", requeued_inside_a_loss)
    with pytest.raises(SystemExit) as exited:
        cvae_mbpo.train(cfg_of(run, "resume=true"))
    assert exited.value.code == 144
    assert isinstance(exited.value.__cause__, RuntimeError)  # what the exit went through
    assert status(run)["state"] == "failed" and status(run)["error"] == "SystemExit: 144"
    monkeypatch.undo()
    cvae_mbpo.train(cfg_of(run, "resume=auto"))
    assert status(run)["state"] == "finished" and status(run)["env_steps"] == 200


def test_a_sigterm_during_a_checkpoint_waits_for_it(tmp_path, monkeypatch):
    import signal

    from torchrl_cvae.pipeline import run_dir as run_dir_module
    from torchrl_cvae.pipeline import run_guard

    run, written = tmp_path / "run", []
    real_save = run_guard.save_checkpoint

    def save_signalled_midway(path, state):
        os.kill(os.getpid(), signal.SIGTERM)
        real_save(path, state)
        written.append(path)

    monkeypatch.setattr(run_guard, "save_checkpoint", save_signalled_midway)
    with pytest.raises(run_dir_module.Terminated):
        cvae_mbpo.train(cfg_of(run))
    assert written == [str(run / "checkpoint.pt")]  # whole, then the stop
    assert status(run)["state"] == "failed"


def test_sigterm_stops_the_run_as_failed_and_resume_auto_continues_it(tmp_path):
    import signal
    import time

    run = tmp_path / "run"
    args = [*TINY, "total_frames=3000", f"run_dir={run}", "resume=auto"]
    proc = subprocess.Popen(
        [sys.executable, "sota_scripts/cvae_mbpo.py", *args],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
    )
    while not (run / "checkpoint.pt").exists():  # polls for a file, asserts nothing on time
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait() != 0
    assert status(run)["state"] == "failed"
    assert status(run)["error"] == "Terminated: stopped by SIGTERM"
    assert status(run)["env_steps"] < 500  # stopped soon after its first checkpoint (at 100)
    cvae_mbpo.train(cfg_of(run, "total_frames=500", "resume=auto"))  # a shorter run's end
    assert status(run)["state"] == "finished" and status(run)["env_steps"] == 500


def _rows_without_times(csv_path):
    import csv

    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    return [{k: v for k, v in r.items() if not k.startswith("time/") and k != "wall_time"} for r in rows]


@pytest.mark.slow
def test_a_preempted_submitit_job_requeues_and_its_csv_equals_an_uninterrupted_run(tmp_path):
    # submitit sends SIGUSR2 to a job that is preempted or near its time limit (timeout_min minus
    # signal_delay_s); its handler requeues the job (max_num_timeout bounds the timeouts: 3 for
    # submitit's local executor, conf/hydra/launcher/slurm.yaml for SLURM), and the
    # requeued job runs the same overrides again: resume=auto continues from the last checkpoint.
    # The signal is sent here once the run has checkpointed, so the test does not race a clock.
    import signal
    import time

    longer = ("preset=smoke", "algorithm=sac", "total_frames=3000", "threads=1", "seed=0")
    command = [
        sys.executable, str(ROOT / "sota_scripts" / "cvae_mbpo.py"), "-m",
        "hydra/launcher=submitit_local", *longer,
        f"run_dir={tmp_path}/runs/" + "seed${seed}",
        f"hydra.sweep.dir={tmp_path}/sweep", "resume=auto",
    ]  # fmt: skip
    run = tmp_path / "runs" / "seed0"
    log = open(tmp_path / "sweep.log", "w+")  # a file, not a pipe that could fill and block
    sweep = subprocess.Popen(command, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)
    signalled = None
    while sweep.poll() is None and signalled is None:
        try:
            now = status(run)
        except (FileNotFoundError, json.JSONDecodeError):  # not yet written, or mid-replace
            now = {}
        if now.get("state") == "running" and now.get("env_steps", 0) >= 300:
            os.kill(now["pid"], signal.SIGUSR2)
            signalled = now["env_steps"]
        time.sleep(0.05)
    sweep.wait(timeout=600)
    log.close()
    output = (tmp_path / "sweep.log").read_text()[-3000:]
    assert signalled is not None, f"finished before it could be preempted: {output}"
    assert sweep.returncode == 0, output
    assert status(run)["state"] == "finished" and status(run)["env_steps"] == 3000
    starts = [json.loads(line) for line in (run / "provenance.jsonl").read_text().splitlines()]
    assert [s["resumed"] for s in starts] == [False, True]  # requeued once, resumed
    uninterrupted = tmp_path / "uninterrupted"
    cfg = validate(compose_run_config(*longer, f"run_dir={uninterrupted}", "progress=false"))
    cvae_mbpo.train(cfg)
    assert _rows_without_times(run / "metrics.csv") == _rows_without_times(
        uninterrupted / "metrics.csv"
    )
