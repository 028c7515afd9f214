"""The index of the committed experiments, ``results/README.md``, generated from their folders.

    python -m torchrl_cvae.analysis.results_index            # writes results/README.md
    python -m torchrl_cvae.analysis.results_index --check    # exit 1 if it is out of date
    torchrl-cvae-results-index --results results --out results/README.md

Run from the repository root (or pass ``--results``). Every folder directly under ``results/`` is
one experiment, and the index has one row for each:

* the folder's name, linking to its ``README.md``, and that README's first ``#`` heading (the
  question or claim the experiment tests);
* its runs: every folder under it that holds a ``metrics.csv`` (``runs/<algorithm>/seed<k>/``,
  or ``runs/<task>/<algorithm>/seed<k>/`` where an experiment spans tasks), and every report of a
  script that writes one JSON file per finished run (``runs/<task>/<model>/seed<k>.json``, as
  ``examples/planning_mpc.py`` does; its commit is its ``code`` entry);
* how many of them are finished and how many are not, by the ``state`` in each run's
  ``status.json`` (``finished``; anything else, such as ``running`` or ``failed``, is not), and
  how many have no ``status.json`` (runs older than that file);
* the commits the runs ran on, from their ``provenance.jsonl`` (short hashes in the order they
  were first used, ``+dirty`` where the code differed from the commit), and how many runs have
  no such record (their README names their code).

It reads only files and needs only the standard library.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

#: What the index says where a README or a record is missing.
NO_README = "(no README.md)"
NO_HEADING = "(README.md has no heading)"

HEADER = """\
# Results

One folder per experiment: its `README.md` says the question or claim it tests, the budget, the
commands in the order they ran, the code commits and the machine, and what is finished; the runs
are under `runs/` (`runs/<algorithm>/seed<k>/`, or `runs/<task>/<algorithm>/seed<k>/` where an
experiment spans tasks), with the tables and curves in `aggregate/` and the figures in
`figures/`.

This file is generated: `python -m torchrl_cvae.analysis.results_index` (or
`torchrl-cvae-results-index`) from the repository root; `--check` fails if it is out of date.
A run is a folder with a `metrics.csv`, or a run's JSON report (`runs/**/seed<k>.json`, written
when it finished); finished and not finished count the `state` in its `status.json`; the commits
come from its `provenance.jsonl` or its report's `code` (runs older than those count as not
recorded, and their experiment's README names their code). The runs still to make, and what
they will cost, are in [BUDGET.md](BUDGET.md), generated from [plan.yaml](plan.yaml)
(`python -m torchrl_cvae.analysis.run_budget`).
"""

COLUMNS = (
    "experiment",
    "question",
    "runs",
    "finished",
    "not finished",
    "no status",
    "commits",
)


@dataclass
class Experiment:
    """One row of the index."""

    name: str
    title: str
    runs: int = 0
    finished: int = 0
    not_finished: int = 0
    no_status: int = 0
    commits: list[str] = field(default_factory=list)
    not_recorded: int = 0

    def cells(self) -> list[str]:
        """The row's table cells, in the order of :data:`COLUMNS`."""
        link = f"[{self.name}]({self.name}/README.md)" if self.title != NO_README else self.name
        return [
            link,
            self.title.replace("|", "\\|"),
            str(self.runs),
            str(self.finished),
            str(self.not_finished),
            str(self.no_status),
            commits_cell(self.commits, self.not_recorded, self.runs),
        ]


def commits_cell(commits: list[str], not_recorded: int, runs: int) -> str:
    """``1648cc0 (16 runs not recorded)``; ``-`` without runs."""
    if runs == 0:
        return "-"
    if not commits:
        return "not recorded"
    text = " ".join(f"`{c}`" for c in commits)
    if not_recorded:
        text += f" ({not_recorded} {'run' if not_recorded == 1 else 'runs'} not recorded)"
    return text


def first_heading(readme: Path) -> str:
    """The text of the first Markdown ``#`` heading of ``readme`` (any level)."""
    if not readme.is_file():
        return NO_README
    for line in readme.read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            text = line.lstrip("#").strip()
            if text:
                return text
    return NO_HEADING


def find_runs(folder: Path) -> list[Path]:
    """Every folder under ``folder`` that holds a ``metrics.csv``, and every JSON report of a run
    (``seed<k>.json`` under ``runs/``), sorted."""
    folders = [path.parent for path in folder.rglob("metrics.csv") if path.is_file()]
    reports = [p for p in (folder / "runs").rglob("seed*.json") if p.is_file()]
    return sorted(folders + reports)


def run_state(run: Path) -> str | None:
    """The ``state`` of the run's ``status.json``; None without one ("unreadable" if broken). A
    JSON report is written when its run finished."""
    if run.suffix == ".json":
        return "finished"
    status = run / "status.json"
    if not status.is_file():
        return None
    try:
        return str(json.loads(status.read_text(encoding="utf-8")).get("state"))
    except (json.JSONDecodeError, AttributeError):
        return "unreadable"


def run_commits(run: Path) -> list[tuple[str, str]]:
    """(time, short commit) of each start recorded in the run's ``provenance.jsonl`` (a JSON
    report: its ``code``, timed by its file name, so that the order stays that of the files)."""
    if run.suffix == ".json":
        code = json.loads(run.read_text(encoding="utf-8")).get("code") or {}
        if not code.get("commit"):
            return []
        return [(run.name, code["commit"][:7] + ("+dirty" if code.get("dirty") else ""))]
    provenance = run / "provenance.jsonl"
    if not provenance.is_file():
        return []
    records = []
    for line in provenance.read_text(encoding="utf-8").splitlines():
        if not line.strip():
            continue
        record = json.loads(line)
        commit = record.get("commit")
        short = "unknown" if commit is None else commit[:7]
        dirty = "+dirty" if record.get("dirty") else ""
        records.append((str(record.get("time", "")), short + dirty))
    return records


def scan_experiment(folder: Path) -> Experiment:
    """The index row of one experiment folder."""
    experiment = Experiment(name=folder.name, title=first_heading(folder / "README.md"))
    starts: list[tuple[str, str]] = []
    for run in find_runs(folder):
        experiment.runs += 1
        state = run_state(run)
        if state is None:
            experiment.no_status += 1
        elif state == "finished":
            experiment.finished += 1
        else:
            experiment.not_finished += 1
        records = run_commits(run)
        if not records:
            experiment.not_recorded += 1
        starts += records
    experiment.commits = list(dict.fromkeys(commit for _, commit in sorted(starts)))
    return experiment


def scan(results: Path) -> list[Experiment]:
    """One row per folder directly under ``results``, by name (hidden folders left out)."""
    folders = [p for p in results.iterdir() if p.is_dir() and not p.name.startswith(".")]
    return [scan_experiment(folder) for folder in sorted(folders, key=lambda p: p.name)]


def render(experiments: list[Experiment]) -> str:
    """The whole index: the header, then the table."""
    lines = [HEADER, "| " + " | ".join(COLUMNS) + " |", "|" + " --- |" * len(COLUMNS)]
    lines += ["| " + " | ".join(e.cells()) + " |" for e in experiments]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check``, compare) the index; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("results"), help="results folder")
    parser.add_argument("--out", type=Path, default=None, help="default: <results>/README.md")
    parser.add_argument(
        "--check", action="store_true", help="exit 1 if the index differs from what is generated"
    )
    args = parser.parse_args(argv)
    if not args.results.is_dir():
        print(f"no results folder at {args.results}", file=sys.stderr)
        return 2
    out = args.out or args.results / "README.md"
    text = render(scan(args.results))
    return write_or_check(out, text, args.check, "torchrl_cvae.analysis.results_index")


def write_or_check(out: Path, text: str, check: bool, module: str) -> int:
    """A generated file: write ``text`` to ``out`` (0), or with ``check`` compare them (0 if
    equal, else 1 with the command that regenerates it, ``python -m <module>``)."""
    if check:
        if out.is_file() and out.read_text(encoding="utf-8") == text:
            return 0
        print(f"{out} is out of date: run `python -m {module}`", file=sys.stderr)
        return 1
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out} ({len(text.splitlines())} lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
