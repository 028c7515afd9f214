"""What every benchmark and investigation writes beside its numbers: the machine, the command and
an atomic JSON file (``benchmarks/``, ``investigations/``)."""

from __future__ import annotations

import json
import os
import platform
import shlex
import sys
from typing import Any

import tensordict
import torch
import torchrl

from torchrl_cvae.utils.precision import cpu_bf16_or_none


def machine_info() -> dict[str, Any]:
    """Platform, CPU, thread count and library versions of this process."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "cpu_bf16": cpu_bf16_or_none(),
        "cpu_count": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "torchrl": torchrl.__version__,
        "tensordict": tensordict.__version__,
    }


def command_line() -> str:
    """This process's command, as typed (with the thread variable, when set)."""
    env = [f"{k}={os.environ[k]}" for k in ("OMP_NUM_THREADS",) if k in os.environ]
    return " ".join([*env, "python", shlex.join(sys.argv)])


def write_json(payload: dict[str, Any], path: str) -> None:
    """Write ``payload`` to ``path`` through a temporary file and a rename (never half a file)."""
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump(payload, f, indent=2)
    os.replace(tmp, path)
    print(f"wrote {path}")
