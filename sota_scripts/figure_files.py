"""What every figure script writes: the figure as PNG and PDF, and a JSON with the command."""

from __future__ import annotations

import json
import shlex
import sys
from typing import Any


def command_of(argv: list[str] | None) -> str:
    """The command line of this script (``argv=None``: the process's own arguments)."""
    return "python " + shlex.join([sys.argv[0], *(sys.argv[1:] if argv is None else argv)])


def save_figure(fig: Any, path: str, dpi: int = 130) -> list[str]:
    """``path.png`` and ``path.pdf``; closes the figure; returns the files written."""
    import matplotlib.pyplot as plt

    written = []
    for ext in ("png", "pdf"):
        fig.savefig(f"{path}.{ext}", dpi=dpi)
        written.append(f"{path}.{ext}")
    plt.close(fig)
    return written


def write_summary(path: str, argv: list[str] | None, **fields: Any) -> None:
    """``path.json``: the command, then ``fields``."""
    with open(f"{path}.json", "w") as f:
        json.dump(dict(command=command_of(argv), **fields), f, indent=1)
