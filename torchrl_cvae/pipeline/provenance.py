"""Where a run's numbers came from: ``<run_dir>/provenance.jsonl``, one line per start or resume.

Each line records the command line, the Hydra overrides of the job, the git commit of the code
(and whether the code, :data:`CODE_PATHS`, differed from it; changed results do not count), the
versions of Python and of the packages that set the numbers, the host, the CPU's instruction set
as torch uses it (``cpu_capability``: a rerun of a seed on another one is another run), whether
the CPU multiplies bfloat16 in hardware (``cpu_bf16``: what ``precision=bf16`` costs there;
``null`` where torch cannot tell) and the torch threads. A run extended or resumed on other code
gets a second line, so a results table can name the code of every segment of every run.
"""

from __future__ import annotations

import json
import os
import platform
import socket
import subprocess
import sys
import time
from importlib import metadata
from typing import Any

#: Distributions whose versions a record holds (what the numbers depend on).
PACKAGES = (
    "torchrl-cvae",
    "torch",
    "torchrl",
    "tensordict",
    "gymnasium",
    "mujoco",
    "numpy",
    "hydra-core",
)
#: What decides a run's numbers, relative to the top of the checkout: a change here makes the
#: record ``dirty``; changed or new files elsewhere (results, runs) do not.
CODE_PATHS = ("torchrl_cvae", "sota_scripts", "pyproject.toml", "requirements")


def git_commit(
    repo_dir: str, paths: tuple[str, ...] = CODE_PATHS
) -> tuple[str | None, bool | None]:
    """The commit checked out at ``repo_dir`` and whether tracked files under ``paths`` differ
    from it; ``(None, None)`` outside a git checkout or without git."""

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", repo_dir, *args], capture_output=True, text=True, check=True, timeout=30
        ).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        pathspecs = [f":(top){path}" for path in paths]
        dirty = bool(git("status", "--porcelain", "--untracked-files=no", "--", *pathspecs))
    except (OSError, subprocess.SubprocessError):
        return None, None
    return commit, dirty


def package_versions(names: tuple[str, ...] = PACKAGES) -> dict[str, str | None]:
    """Installed version of each distribution; ``None`` for one that is not installed."""
    versions: dict[str, str | None] = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def hydra_overrides() -> list[str] | None:
    """The command-line overrides of this Hydra job (a multirun's: this job's own values), or
    ``None`` when no Hydra app runs (a config composed in Python)."""
    # Imported here, as torch below: aggregate.py only reads records and should not pay for them.
    from hydra.core.hydra_config import HydraConfig

    return list(HydraConfig.get().overrides.task) if HydraConfig.initialized() else None


def provenance_record(resumed: bool) -> dict[str, Any]:
    """What :func:`append_provenance` writes for the process starting (or resuming) a run now."""
    import torch

    from torchrl_cvae.utils.precision import cpu_bf16_or_none

    here = os.path.dirname(os.path.abspath(__file__))
    commit, dirty = git_commit(here)
    top = _checkout_top(here)
    return dict(
        time=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        resumed=resumed,
        argv=[_portable(sys.argv[0], top), *sys.argv[1:]] if sys.argv else [],
        overrides=hydra_overrides(),
        cwd=_portable(os.getcwd(), top),
        commit=commit,
        dirty=dirty,
        python=platform.python_version(),
        versions=package_versions(),
        host=socket.gethostname(),
        cpu_capability=torch.backends.cpu.get_cpu_capability(),
        cpu_bf16=cpu_bf16_or_none(),
        torch_threads=torch.get_num_threads(),
    )


def _checkout_top(path: str) -> str | None:
    try:
        return subprocess.run(
            ["git", "-C", path, "rev-parse", "--show-toplevel"],
            capture_output=True,
            text=True,
            check=True,
            timeout=30,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None


def _portable(path: str, top: str | None) -> str:
    # A record kept with the results names paths inside the checkout relative to its top, so
    # that no path of the machine that ran it is committed.
    if top is None or not os.path.isabs(path):
        return path
    relative = os.path.relpath(path, top)
    return path if relative.startswith("..") else relative


def append_provenance(path: str, record: dict[str, Any]) -> None:
    """Append ``record`` as one JSON line to ``path``."""
    with open(path, "a") as f:
        f.write(json.dumps(record) + "\n")


def read_provenance(path: str) -> list[dict[str, Any]]:
    """The records of a ``provenance.jsonl``, oldest first; ``[]`` if there is none."""
    if not os.path.isfile(path):
        return []
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]
