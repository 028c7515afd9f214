"""The README's code runs as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_has_the_api_example():
    assert any("CVAEWorldModel" in block for block in python_blocks())


def test_readme_python_blocks_run(capsys):
    for block in python_blocks():
        exec(compile(block, str(README), "exec"), {"__name__": "__readme__"})
    assert "torch.Size([256, 5])" in capsys.readouterr().out


def test_readme_test_command_is_what_ci_runs():
    ci = (README.parent / ".ci" / "run").read_text().splitlines()
    commands = [line for line in ci if line.strip() and not line.lstrip().startswith("#")]
    # set -euo pipefail; cd to the repo root; then exactly the README's command, no extra flags
    assert commands[-1].strip() == "bash scripts/test.sh --all"
    lines = README.read_text().splitlines()
    assert (
        "bash scripts/test.sh --all   # both tiers, the strict docs build and a fresh install "
        "(what CI runs)"
        in lines
    )
    assert "bash scripts/test.sh   # the fast tier: unit tests, doctests, one smoke run" in lines


def test_readme_is_short():
    # The README is the front page; the docs site holds the rest.
    assert len(README.read_text().splitlines()) <= 250
