"""What every figure script writes: the figure as PNG and PDF, and a JSON with the command."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from typing import Any


def run_figure_parser(doc: str, name: str) -> argparse.ArgumentParser:
    """The arguments of a script that reads run folders and writes ``<out>/<name>.*`` files."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("run_dirs", nargs="+")
    parser.add_argument("--out", default=".", help=f"folder of {name}.{{png,pdf,json}}")
    parser.add_argument("--name", default=name, help="file name without extension")
    return parser


def command_of(argv: list[str] | None) -> str:
    """The command line that reruns this tool (``argv=None``: the process's own arguments):
    ``python -m <module> ...`` or the console script's name, never a path of this machine."""
    main_spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    if main_spec is not None and main_spec.name.startswith("torchrl_cvae."):
        head = ["python", "-m", main_spec.name.removesuffix(".__main__")]
    else:  # a console script (torchrl-cvae-aggregate ...), or a caller's own main(argv)
        head = [os.path.basename(sys.argv[0])]
    return shlex.join([*head, *(sys.argv[1:] if argv is None else argv)])


def seeds_label(n: int) -> str:
    """How a legend counts the seeds behind a curve: "1 seed", "3 seeds"."""
    return "1 seed" if n == 1 else f"{n} seeds"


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
