"""The generated index of experiments (results/README.md), and no machine paths in results."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from torchrl_cvae.analysis import results_index

ROOT = Path(__file__).resolve().parents[2]

#: An absolute path of the machine that made a file (its checkout, a worktree, a home folder).
MACHINE_PATH = "/work/|/tmp/|/root/|/home/"


def _run(folder: Path, state: str | None = None, commits: tuple[tuple[str, str, bool], ...] = ()):
    """A run folder: metrics.csv, a status.json with ``state``, one provenance line per
    (time, commit, dirty)."""
    folder.mkdir(parents=True)
    (folder / "metrics.csv").write_text("env_steps,eval/return_mean\n250,1.0\n")
    if state is not None:
        (folder / "status.json").write_text(json.dumps({"state": state, "env_steps": 250}))
    lines = [json.dumps({"time": t, "commit": c, "dirty": d}) for t, c, d in commits]
    if lines:
        (folder / "provenance.jsonl").write_text("\n".join(lines) + "\n")


def _tree(tmp_path: Path) -> Path:
    results = tmp_path / "results"
    a = results / "exp_a"
    _run(
        a / "runs" / "mbpo" / "seed0",
        "finished",
        (("2026-01-02T00:00:00Z", "b" * 40, False), ("2026-01-03T00:00:00Z", "b" * 40, True)),
    )
    _run(a / "runs" / "mbpo" / "seed1", "running", (("2026-01-01T00:00:00Z", "a" * 40, False),))
    _run(a / "runs" / "sac" / "seed0", "failed")
    (a / "aggregate").mkdir()
    (a / "aggregate" / "summary.md").write_text("no metrics here\n")
    (a / "README.md").write_text("Intro line\n\n# Does A beat B? | claim (a)\n\n## Commands\n")
    _run(results / "exp_b" / "runs" / "true", None)  # an old run: no status, no provenance
    (results / "exp_b" / "README.md").write_text("no heading at all\n")
    (results / "empty").mkdir()  # no README, no runs
    (results / ".hidden").mkdir()
    (results / "notes.txt").write_text("a file, not an experiment\n")
    return results


def test_index_of_a_synthetic_tree(tmp_path):
    results = _tree(tmp_path)
    assert results_index.main(["--results", str(results)]) == 0
    lines = (results / "README.md").read_text().splitlines()
    table = lines[lines.index("| " + " | ".join(results_index.COLUMNS) + " |") :]
    assert table[2:] == [
        "| empty | (no README.md) | 0 | 0 | 0 | 0 | - |",
        "| [exp_a](exp_a/README.md) | Does A beat B? \\| claim (a) | 3 | 1 | 2 | 0 | "
        "`aaaaaaa` `bbbbbbb` `bbbbbbb+dirty` (1 run not recorded) |",
        "| [exp_b](exp_b/README.md) | (README.md has no heading) | 1 | 0 | 0 | 1 | not recorded |",
    ]
    assert results_index.main(["--results", str(results), "--check"]) == 0
    _run(results / "exp_b" / "runs" / "false", "finished")  # a new run: the index is stale
    assert results_index.main(["--results", str(results), "--check"]) == 1


def test_check_without_an_index_fails(tmp_path, capsys):
    results = _tree(tmp_path)
    assert results_index.main(["--results", str(results), "--check"]) == 1
    assert "out of date" in capsys.readouterr().err
    assert results_index.main(["--results", str(tmp_path / "absent")]) == 2


def test_committed_index_is_up_to_date():
    assert results_index.main(["--results", str(ROOT / "results"), "--check"]) == 0, (
        "results/README.md is out of date: python -m torchrl_cvae.analysis.results_index"
    )


@pytest.mark.skipif(
    shutil.which("git") is None or not (ROOT / ".git").exists(), reason="needs a git checkout"
)
def test_no_machine_paths_in_committed_results():
    found = subprocess.run(
        ["git", "grep", "-nE", MACHINE_PATH, "--", "results", "benchmarks/results"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert found.returncode == 1 and not found.stdout, (
        "absolute machine paths (record paths relative to the repository root):\n" + found.stdout
    )


def test_json_reports_count_as_finished_runs_with_the_commit_of_their_code(tmp_path):
    runs = tmp_path / "results" / "planning" / "runs" / "reacher" / "cvae"
    runs.mkdir(parents=True)
    (tmp_path / "results" / "planning" / "README.md").write_text("# Planning\n")
    (runs / "seed0.json").write_text(json.dumps({"eval_returns": [1.0]}))  # older: no code
    code = {"commit": "c" * 40, "dirty": True}
    (runs / "seed1.json").write_text(json.dumps({"eval_returns": [1.0], "code": code}))
    (runs / "seed1.log").write_text("console output, not a run\n")
    (row,) = results_index.scan(tmp_path / "results")
    assert (row.runs, row.finished, row.not_finished, row.no_status) == (2, 2, 0, 0)
    assert row.commits == ["ccccccc+dirty"] and row.not_recorded == 1
