"""provenance.jsonl: the commit, versions and command of each start of a run."""

import subprocess
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[2]

from torchrl_cvae.pipeline.provenance import (
    append_provenance,
    git_commit,
    package_versions,
    provenance_record,
    read_provenance,
)


def git(repo, *args):
    subprocess.run(
        ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t", *args],
        check=True,
        capture_output=True,
    )


def test_git_commit_and_whether_the_code_changed(tmp_path):
    git(tmp_path, "init", "-q")
    for path in ("sota_scripts/a.py", "results/a.csv"):
        (tmp_path / path).parent.mkdir()
        (tmp_path / path).write_text("1\n")
    git(tmp_path, "add", ".")
    git(tmp_path, "commit", "-q", "-m", "a")
    head = subprocess.run(
        ["git", "-C", str(tmp_path), "rev-parse", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    (tmp_path / "sota_scripts" / "new.py").write_text("")  # untracked: not the run's code
    (tmp_path / "results" / "a.csv").write_text("2\n")  # results change as runs go on
    assert git_commit(str(tmp_path / "sota_scripts")) == (head, False)
    (tmp_path / "sota_scripts" / "a.py").write_text("2\n")
    assert git_commit(str(tmp_path / "sota_scripts")) == (head, True)


def test_outside_a_git_checkout_the_commit_is_unknown(tmp_path):
    assert git_commit(str(tmp_path)) == (None, None)


def test_versions_of_installed_and_missing_packages():
    versions = package_versions(("torch", "no-such-distribution-xyz"))
    assert versions == {"torch": torch.__version__, "no-such-distribution-xyz": None}


def test_records_append_one_line_per_start(tmp_path):
    path = tmp_path / "provenance.jsonl"
    assert read_provenance(path) == []
    for resumed in (False, True):
        append_provenance(path, provenance_record(resumed=resumed))
    first, second = read_provenance(path)
    assert (first["resumed"], second["resumed"]) == (False, True)
    assert first["overrides"] is None  # no Hydra app runs here
    assert first["torch_threads"] == torch.get_num_threads() and first["argv"][1:] == sys.argv[1:]
    assert first["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert first["cpu_bf16"] in (True, False)


def test_paths_inside_the_checkout_are_recorded_relative_to_it(monkeypatch):
    # a record kept with committed results must not name a path of the machine that ran it
    monkeypatch.chdir(ROOT / "torchrl_cvae")
    monkeypatch.setattr(sys, "argv", [str(ROOT / "sota_scripts" / "cvae_mbpo.py"), "seed=1"])
    record = provenance_record(resumed=False)
    assert record["cwd"] == "torchrl_cvae"
    assert record["argv"] == ["sota_scripts/cvae_mbpo.py", "seed=1"]
    monkeypatch.chdir("/")  # outside the checkout: as it is
    assert provenance_record(resumed=False)["cwd"] == "/"


def test_reading_records_does_not_import_hydra():
    # the analysis tools read provenance.jsonl files; only writing a record needs Hydra.
    code = "import sys, torchrl_cvae.pipeline.provenance; print('hydra' in sys.modules)"
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert done.stdout.strip() == "False"
