"""Every number of the results pages, recomputed from the committed files.

    python -m torchrl_cvae.analysis.results_numbers --check       # fails listing every mismatch
    python -m torchrl_cvae.analysis.results_numbers --list        # what is declared, and how

The results pages (``docs/results/*.md``, the calibration and gating sections of
``docs/beyond-the-paper.md``, the results tables of ``docs/algorithms/*.md``, the verdict table of
``README.md``) quote numbers that come from the runs' ``metrics.csv`` files and from the
aggregate, figure, calibration and benchmark files beside them. This module holds,
for those numbers, a declarative table (:data:`DECLARED`, built by :func:`declarations`):

* :class:`Table`: a markdown table of a page, found by its header row; a function of the files
  gives, per row (keyed by the row's first cell), the recomputed text of every other cell.
* :class:`Quote`: a piece of text of a page (whitespace-insensitive, as the markdown source has
  it); a function of the files gives the recomputed text of each number in it, in order, or
  :data:`GIVEN` for a number that is an input rather than a result (a threshold, a
  hyper-parameter; the reason is the quote's ``why``).
* :class:`Unchecked`: a piece of text whose numbers are deliberately not recomputed, with the
  reason (a machine-speed estimate from an experiment record, a benchmark page of its own).

A number is compared as text, after the rounding the page uses, so ``0.105`` and ``0.10`` differ;
only U+2212 and ``-`` count as the same minus sign. The functions read the raw files (the runs'
``metrics.csv`` through :func:`torchrl_cvae.analysis.aggregate.load_runs`, and the JSON and CSV
files that the figure and calibration scripts wrote); they never take a value from a page.

Coverage: in the regions of the scopes (per page and section: its tables, its **Verdict.**
paragraph, its bullet items) every number must lie in a declared :class:`Table`, :class:`Quote`
or :class:`Unchecked`, so a new number cannot be added unchecked. Out of scope by design: a
table's header row and first column (labels, env steps of the columns), numbers inside inline
code and link targets, figure, equation and section numbers (``Fig. 9``, ``eq. 10``, ``§2``),
seed identifiers (``seed 4``, ``seeds 0–4``), ``1σ``/``2σ``, the pages' plain paragraphs and
code blocks outside the regions (budgets, sizes, commands), the protocol bullets and the claim (b)
paragraph of ``docs/results/index.md`` (budgets and seed counts of runs, some not finished), the
"Decision rule for the 10-seed runs" sections (the rule's parameters, stated before the runs), the
prose of ``docs/beyond-the-paper.md`` above its gate-cost section, and the experiment records
``results/*/README.md`` but for their run tables (env steps, wall time, last status update of
each run, checked against its ``metrics.csv`` and ``status.json``; the records of experiments
still running, ``paper150_hopper`` and ``planning_mpc``, are left out). A quote that is in a plain
paragraph is checked all the same; it is only the coverage that stops at the regions.

The bootstrap intervals of the IQM are read from the aggregate's ``iqm.csv`` (rerunning 20,000
bootstrap draws per table is not a fast check, and the committed files were made before the
bootstrap was seeded); the IQM's point estimate is recomputed from the raw returns, and a file
whose point estimate differs from it is reported too.
"""

from __future__ import annotations

import argparse
import functools
import json
import re
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = [
    "GIVEN",
    "Files",
    "Problem",
    "Quote",
    "Scope",
    "Table",
    "Unchecked",
    "check",
    "declarations",
    "main",
    "numbers",
]

ROOT = Path(__file__).resolve().parents[2]


class _Given:
    """A number that is an input of the results (a threshold, a hyper-parameter), not one."""

    def __repr__(self) -> str:
        return "GIVEN"


#: In a :class:`Quote`'s values: this number is an input (its ``why`` says which), not checked.
GIVEN = _Given()


@dataclass(frozen=True)
class Table:
    """A markdown table of ``page``, found by its header row (whitespace-insensitive).
    ``rows(files)`` gives ``{first cell: [text of each other cell]}``; the numbers of each cell
    must equal those of the recomputed text, in order (words and formatting are not compared).
    A row's first cell is compared without backticks and bold markers; a recomputed cell may be
    :data:`GIVEN` (not compared; ``why`` says why)."""

    page: str
    header: str
    rows: Callable[[Files], dict[str, Sequence[object]]]
    source: str = ""
    #: Only the tables under a heading that starts with this (tables with the same header).
    section: str = ""
    #: How many leading cells make a row's key (joined by `` / ``); they are not compared.
    key_columns: int = 1
    #: Why a cell given as :data:`GIVEN` is not recomputed.
    why: str = ""
    #: True: in every column the bold cells are exactly those with the column's highest number.
    bold_max: bool = False


@dataclass(frozen=True)
class Quote:
    """A piece of text of ``page``; ``values(files)`` gives the recomputed text of each number in
    it (as :func:`numbers` finds them), in order, or :data:`GIVEN` (see ``why``)."""

    page: str
    text: str
    values: Callable[[Files], Sequence[object]]
    source: str = ""
    why: str = ""
    #: A statement of the quote in words ("two of the five fell back", "the intervals
    #: overlap"), tested on the files: a function returning True when it holds.
    holds: Callable[[Files], bool] | None = None


@dataclass(frozen=True)
class Unchecked:
    """A piece of text of ``page`` whose numbers are deliberately not recomputed: ``why``."""

    page: str
    text: str
    why: str


@dataclass(frozen=True)
class Scope:
    """Where every number must be declared: in ``page``, under the headings whose text starts with
    one of ``sections`` (``None``: the whole page), the regions named in ``kinds``
    (``tables``, ``verdict``, ``bullets``)."""

    page: str
    sections: tuple[str, ...] | None = None
    kinds: tuple[str, ...] = ("tables", "verdict", "bullets")
    #: Headings (prefixes) left out, e.g. a decision rule's parameters, stated before the runs.
    skip_sections: tuple[str, ...] = ()


@dataclass
class Problem:
    """One failure of the check: where, what the page says, what the files say."""

    page: str
    where: str
    quoted: str
    recomputed: str

    def __str__(self) -> str:
        return (
            f"{self.page}: {self.where}: page says {self.quoted!r}, files say {self.recomputed!r}"
        )


# ---------------------------------------------------------------------------------------------
# Numbers in markdown text

_NUMBER = re.compile(
    r"(?:(?<![\w.,])[−-])?(?<![\w.])(?:\d{1,3}(?:,\d{3})+|\d+)(?:\.\d+)?(?!\w|\.\d)"
)
#: Spans whose digits are not numbers of a result (see the module docstring).
_MASKS = [
    re.compile(r"`[^`]*`"),  # inline code
    re.compile(r"\]\([^)]*\)"),  # link targets
    re.compile(r"<!--.*?-->", re.DOTALL),
    re.compile(r"\bFigs?\.\s*\d+[a-z]?(?:/[a-z])?(?:(?:\s*(?:,|and)\s*)\d+[a-z]?)*"),
    re.compile(r"\beq\.\s*\d+"),
    re.compile(r"§\d+"),
    re.compile(r"\bseeds?\s+\d+(?![.\d])(?:\s*(?:–|-|,|and|/)\s*\d+(?![.\d]))*"),
    re.compile(r"\d+σ"),
]


def _masked(text: str) -> str:
    for mask in _MASKS:
        text = mask.sub(lambda m: " " * len(m.group(0)), text)
    return text


def _number_spans(text: str) -> list[tuple[int, int, str]]:
    return [(m.start(), m.end(), m.group(0)) for m in _NUMBER.finditer(_masked(text))]


def numbers(text: str) -> list[str]:
    """The numbers of a piece of markdown, in order, as written (``3,550``, ``−13.7``,
    ``0.84``), without those the module docstring puts out of scope.

    >>> numbers("3,550 against `seed4` and −13.7 (Fig. 9, seed 4), 0.23–0.33×")
    ['3,550', '−13.7', '0.23', '0.33']
    """
    return [n for _, _, n in _number_spans(text)]


def _same(a: str, b: str) -> bool:
    return a.replace("−", "-") == b.replace("−", "-")


def _squash(text: str) -> str:
    return re.sub(r"\s+", " ", text).strip()


# ---------------------------------------------------------------------------------------------
# Pages: regions (tables, verdict, bullets) by section


@dataclass
class _Region:
    kind: str
    section: str
    text: str  # whitespace squashed
    rows: list[list[str]] = field(default_factory=list)  # tables only


def _split_row(line: str) -> list[str]:
    cells = re.split(r"(?<!\\)\|", line.strip().strip("|"))
    return [c.strip() for c in cells]


def _regions(markdown: str) -> list[_Region]:
    """The tables, **Verdict.** paragraphs and bullet items of a page, outside code blocks, each
    with the heading it sits under."""
    out: list[_Region] = []
    section, fenced = "", False
    lines = markdown.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.lstrip().startswith("```"):
            fenced = not fenced
            i += 1
            continue
        if fenced:
            i += 1
            continue
        if re.match(r"#{1,6} ", line):
            section = line.lstrip("#").strip()
            i += 1
            continue
        if line.startswith("|"):
            block = []
            while i < len(lines) and lines[i].startswith("|"):
                block.append(lines[i])
                i += 1
            rows = [_split_row(row) for row in block]
            rows = [r for r in rows if not all(re.fullmatch(r":?-+:?", c) for c in r)]
            out.append(_Region("tables", section, _squash(block[0]), rows))
            continue
        if line.startswith("**Verdict.**"):
            block = [line]
            i += 1
            while i < len(lines) and lines[i].strip():
                block.append(lines[i])
                i += 1
            out.append(_Region("verdict", section, _squash(" ".join(block))))
            continue
        bullet = re.match(r"(\s*)- ", line)
        if bullet:
            indent = len(bullet.group(1))
            block = [line]
            i += 1
            while (
                i < len(lines)
                and lines[i].strip()
                and not re.match(r"\s*- ", lines[i])
                and len(lines[i]) - len(lines[i].lstrip()) > indent
            ):
                block.append(lines[i])
                i += 1
            out.append(_Region("bullets", section, _squash(" ".join(block))))
            continue
        i += 1
    return out


def _page_text(markdown: str) -> str:
    """The page without its code blocks, whitespace squashed (what quotes are matched against)."""
    return _squash(re.sub(r"^\s*```.*?^\s*```", " ", markdown, flags=re.DOTALL | re.MULTILINE))


def _key(cell: str) -> str:
    return cell.replace("`", "").replace("**", "").strip()


# ---------------------------------------------------------------------------------------------
# The files


class Files:
    """Cached readers of the committed files under ``root``: runs (``metrics.csv`` with their
    ``config.yaml``), CSV and JSON files."""

    def __init__(self, root: Path | str = ROOT):
        self.root = Path(root)
        self._cache: dict = {}

    def cached(self, key, make):
        """``make()``, computed once per ``key``."""
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    def csv(self, path: str) -> pd.DataFrame:
        """A CSV file under the root."""
        return self.cached(("csv", path), lambda: pd.read_csv(self.root / path))

    def json(self, path: str):
        """A JSON file under the root."""
        return self.cached(("json", path), lambda: json.loads((self.root / path).read_text()))

    def runs(self, *paths: str, seeds: tuple[int, ...] | None = None) -> pd.DataFrame:
        """Every evaluation of the runs under ``paths`` (:func:`aggregate.load_runs`), with the
        cost columns and ``model/rounds``."""
        from torchrl_cvae.analysis.aggregate import COST_COLUMNS, load_runs

        columns = (*COST_COLUMNS.values(), "model/rounds", "model/rollout_length")

        def load():
            return load_runs(
                [str(self.root / p) for p in paths],
                list(seeds) if seeds is not None else None,
                columns=columns,
            )

        return self.cached(("runs", paths, seeds), load)

    def config(self, run_dir: str, key: str):
        """A value of a run's ``config.yaml`` (dotted ``key``)."""
        from omegaconf import OmegaConf

        cfg = self.cached(
            ("config", run_dir), lambda: OmegaConf.load(Path(run_dir) / "config.yaml")
        )
        return OmegaConf.select(cfg, key, throw_on_missing=True)


# ---------------------------------------------------------------------------------------------
# The check


@functools.cache
def _pattern(text: str) -> re.Pattern:
    """A quote as a pattern: its words as written, each of its numbers any number, so that a page
    whose number changed still matches and the change is reported as a mismatch."""
    quoted, pieces, end = _squash(text), [], 0
    for start, stop, _ in _number_spans(quoted):
        pieces += [re.escape(quoted[end:start]), _NUMBER.pattern]
        end = stop
    pieces.append(re.escape(quoted[end:]))
    return re.compile("".join(pieces))


def _find(text: str, page_text: str) -> list[tuple[int, int, str]]:
    """The occurrences of a quote in a (squashed) text: (start, end, the text found)."""
    return [(m.start(), m.end(), m.group(0)) for m in _pattern(text).finditer(page_text)]


def _compare(page: str, where: str, quoted: Sequence[str], recomputed: Sequence[object]):
    problems = []
    if len(quoted) != len(recomputed):
        problems.append(
            Problem(page, where, " ".join(quoted), f"{len(recomputed)} values: {recomputed!r}")
        )
        return problems
    for q, r in zip(quoted, recomputed):
        if r is GIVEN:
            continue
        if not _same(q, str(r)):
            problems.append(Problem(page, where, q, str(r)))
    return problems


def _evaluate(
    name: str, make: Callable[[Files], object], files: Files, page: str
) -> tuple[object, list[Problem]]:
    # A missing file or column, or any error of a recomputation, is a failure of the check, named.
    try:
        return make(files), []
    except Exception as err:  # noqa: BLE001
        return None, [Problem(page, name, "", f"cannot recompute: {type(err).__name__}: {err}")]


def _bold_max(table: Table, region: _Region) -> list[Problem]:
    """The columns of a table whose bold cells are not the cells of its highest number."""
    problems = []
    header, rows = region.rows[0], region.rows[1:]
    for col in range(table.key_columns, len(header)):
        cells = [row[col] for row in rows if col < len(row)]
        values = [float(numbers(c)[0].replace("−", "-").replace(",", "")) for c in cells]
        best = max(values)
        bold = [c.startswith("**") for c in cells]
        if bold != [v == best for v in values]:
            problems.append(
                Problem(
                    table.page,
                    f"table {table.header[:40]!r}, column {header[col]!r}",
                    "bold: " + " ".join(c for c, b in zip(cells, bold) if b),
                    f"highest: {best:g}",
                )
            )
    return problems


def check(
    declared: Iterable[Table | Quote | Unchecked],
    scopes: Iterable[Scope],
    files: Files,
    root: Path | str | None = None,
) -> list[Problem]:
    """Every mismatch between the pages under ``root`` (default: the files' root) and the
    recomputed numbers of ``declared``, and every number of ``scopes``'s regions that no
    declaration covers."""
    root = Path(root) if root is not None else files.root
    declared = list(declared)
    problems: list[Problem] = []
    texts: dict[str, str] = {}

    def page_text(page: str) -> str:
        if page not in texts:
            texts[page] = (root / page).read_text()
        return texts[page]

    # 1. Every declaration against its page.
    for item in declared:
        if isinstance(item, Table):
            regions = [
                r
                for r in _regions(page_text(item.page))
                if r.kind == "tables"
                and r.text == _squash(item.header)
                and r.section.startswith(item.section)
            ]
            if not regions:
                problems.append(Problem(item.page, "table", item.header, "no such table"))
                continue
            expected, failed = _evaluate(item.header, item.rows, files, item.page)
            problems += failed
            if failed:
                continue
            expected = {_key(k): v for k, v in expected.items()}
            for region in regions:
                n = item.key_columns
                for row in region.rows[1:]:
                    key = " / ".join(_key(c) for c in row[:n])
                    where = f"table {item.header[:40]!r}, row {key!r}"
                    if key not in expected:
                        problems.append(Problem(item.page, where, " | ".join(row), "no such row"))
                        continue
                    cells = row[n:]
                    if len(cells) != len(expected[key]):
                        problems.append(
                            Problem(item.page, where, " | ".join(cells), repr(expected[key]))
                        )
                        continue
                    for col, (cell, exp) in enumerate(zip(cells, expected[key]), start=n):
                        if exp is GIVEN:
                            continue
                        header = region.rows[0][col] if col < len(region.rows[0]) else col
                        problems += _compare(
                            item.page,
                            f"{where}, column {header!r}",
                            numbers(cell),
                            numbers(str(exp)),
                        )
            if item.bold_max:
                for region in regions:
                    problems += _bold_max(item, region)
        else:
            found = _find(item.text, _page_text(page_text(item.page)))
            if not found:
                problems.append(Problem(item.page, "quote", item.text, "not in the page"))
                continue
            if isinstance(item, Quote):
                values, failed = _evaluate(item.text, item.values, files, item.page)
                problems += failed
                if not failed:
                    for _, _, occurrence in found:
                        problems += _compare(
                            item.page,
                            f"quote {item.text[:50]!r}",
                            numbers(occurrence),
                            list(values),
                        )
                if item.holds is not None:
                    held, failed = _evaluate(item.text, item.holds, files, item.page)
                    problems += failed
                    if not failed and not held:
                        problems.append(
                            Problem(item.page, "statement", item.text, "does not hold in the files")
                        )

    # 2. Every number of the scopes' regions is declared.
    for scope in scopes:
        tables = {
            (_squash(t.header), t.section)
            for t in declared
            if isinstance(t, Table) and t.page == scope.page
        }
        quotes = [
            _squash(q.text)
            for q in declared
            if isinstance(q, (Quote, Unchecked)) and q.page == scope.page
        ]
        for region in _regions(page_text(scope.page)):
            if region.kind not in scope.kinds:
                continue
            if scope.sections is not None and not region.section.startswith(scope.sections):
                continue
            if scope.skip_sections and region.section.startswith(scope.skip_sections):
                continue
            if region.kind == "tables":
                if (region.text, region.section) in tables or any(
                    text == region.text and region.section.startswith(section)
                    for text, section in tables
                ):
                    continue
                cells = [c for row in region.rows[1:] for c in row[1:]]
                found = [n for c in cells for n in numbers(c)]
                if found:
                    problems.append(
                        Problem(
                            scope.page,
                            f"undeclared table under {region.section!r}",
                            region.text,
                            f"{len(found)} numbers not declared: {' '.join(found[:8])}",
                        )
                    )
                continue
            covered = np.zeros(len(region.text), dtype=bool)
            for quote in quotes:
                for start, stop, _ in _find(quote, region.text):
                    covered[start:stop] = True
            loose = [n for s, e, n in _number_spans(region.text) if not covered[s:e].all()]
            if loose:
                problems.append(
                    Problem(
                        scope.page,
                        f"undeclared numbers in a {region.kind} item under {region.section!r}",
                        region.text[:120],
                        f"not declared: {' '.join(loose)}",
                    )
                )
    return problems


# ---------------------------------------------------------------------------------------------
# Formatting: the roundings the pages use


def _signed(text: str) -> str:
    """U+2212 for the minus; no sign on a number that rounds to zero (``0.00``, not ``−0.00``)."""
    if text.startswith("-") and not text.strip("-0."):
        text = text[1:]
    return text.replace("-", "−")


def f1(x: float) -> str:
    """One decimal, U+2212 for the minus."""
    return _signed(f"{x:.1f}")


def f2(x: float) -> str:
    """Two decimals."""
    return _signed(f"{x:.2f}")


def f3(x: float) -> str:
    """Three decimals."""
    return _signed(f"{x:.3f}")


def sig(x: float, digits: int) -> str:
    """``digits`` significant digits, written out (``0.00002``, ``30``), not in e-notation."""
    text = np.format_float_positional(
        float(x), precision=digits, unique=False, fractional=False, trim="k"
    )
    return _signed(text.rstrip("."))


def steps(x: float) -> str:
    """Env steps with a thousands comma."""
    return f"{int(x):,}"


def integer(x: float) -> str:
    """A whole number (a count)."""
    return f"{float(x):.0f}"


# The declarations live in their own module; they are loaded on first use.
def declarations() -> tuple[list, list[Scope]]:
    """The declared numbers of the results pages and the scopes of the coverage check."""
    from torchrl_cvae.analysis import results_numbers_declared as declared

    return declared.DECLARED, declared.SCOPES


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="fail listing every mismatch")
    parser.add_argument("--list", action="store_true", help="list the declarations")
    parser.add_argument("--root", default=str(ROOT), help="repository root")
    args = parser.parse_args(argv)
    declared, scopes = declarations()
    if args.list:
        for item in declared:
            kind = type(item).__name__
            text = item.header if isinstance(item, Table) else item.text
            note = getattr(item, "source", "") or getattr(item, "why", "")
            print(f"{item.page}\t{kind}\t{_squash(text)[:70]}\t{note}")
    problems = check(declared, scopes, Files(args.root))
    for problem in problems:
        print(problem)
    n_tables = sum(isinstance(d, Table) for d in declared)
    n_quotes = sum(isinstance(d, Quote) for d in declared)
    n_unchecked = sum(isinstance(d, Unchecked) for d in declared)
    print(
        f"{len(problems)} problems; {n_tables} tables, {n_quotes} quotes declared, "
        f"{n_unchecked} spans deliberately unchecked",
        file=sys.stderr,
    )
    if problems:
        print(
            "A page that says something else than its files: correct the page (or the files). "
            "A quote no longer in its page, or an undeclared number: update the declarations in "
            "torchrl_cvae/analysis/results_numbers_declared.py (a Table, a Quote, or an "
            "Unchecked with its reason).",
            file=sys.stderr,
        )
    return 1 if (problems and args.check) else 0


if __name__ == "__main__":
    # The declarations import this module by its name: run that one, not a second copy.
    from torchrl_cvae.analysis.results_numbers import main as _main

    sys.exit(_main())
