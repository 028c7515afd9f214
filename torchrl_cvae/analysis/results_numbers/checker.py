"""The check: every declared number against its page, and the coverage of the scopes."""

from __future__ import annotations

import functools
import re
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from torchrl_cvae.analysis.results_numbers.files import Files
from torchrl_cvae.analysis.results_numbers.items import (
    GIVEN,
    Problem,
    Quote,
    Scope,
    Table,
    Unchecked,
)
from torchrl_cvae.analysis.results_numbers.markdown import (
    NUMBER,
    Region,
    cell_key,
    number_spans,
    numbers,
    page_regions,
    quotable_text,
    same_number,
    squash,
)


@functools.cache
def _pattern(text: str) -> re.Pattern:
    """A quote as a pattern: its words as written, each of its numbers any number, so that a page
    whose number changed still matches and the change is reported as a mismatch."""
    quoted, pieces, end = squash(text), [], 0
    for start, stop, _ in number_spans(quoted):
        pieces += [re.escape(quoted[end:start]), NUMBER.pattern]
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
        if not same_number(q, str(r)):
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


def _bold_max(table: Table, region: Region) -> list[Problem]:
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
                for r in page_regions(page_text(item.page))
                if r.kind == "tables"
                and r.text == squash(item.header)
                and r.section.startswith(item.section)
            ]
            if not regions:
                problems.append(Problem(item.page, "table", item.header, "no such table"))
                continue
            expected, failed = _evaluate(item.header, item.rows, files, item.page)
            problems += failed
            if failed:
                continue
            expected = {cell_key(k): v for k, v in expected.items()}
            for region in regions:
                n = item.key_columns
                for row in region.rows[1:]:
                    key = " / ".join(cell_key(c) for c in row[:n])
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
            found = _find(item.text, quotable_text(page_text(item.page)))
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
            (squash(t.header), t.section)
            for t in declared
            if isinstance(t, Table) and t.page == scope.page
        }
        quotes = [
            squash(q.text)
            for q in declared
            if isinstance(q, (Quote, Unchecked)) and q.page == scope.page
        ]
        for region in page_regions(page_text(scope.page)):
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
            loose = [n for s, e, n in number_spans(region.text) if not covered[s:e].all()]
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
