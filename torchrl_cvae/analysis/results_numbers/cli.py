"""Every number of the results pages, recomputed from the committed files: the command line."""

from __future__ import annotations

import argparse
import sys

from torchrl_cvae.analysis.results_numbers.checker import check
from torchrl_cvae.analysis.results_numbers.files import Files
from torchrl_cvae.analysis.results_numbers.items import ROOT, Quote, Scope, Table, Unchecked
from torchrl_cvae.analysis.results_numbers.markdown import squash


def declarations() -> tuple[list, list[Scope]]:
    """The declared numbers of the results pages and the scopes of the coverage check."""
    # Imported on first use: the declarations read pandas and scipy, which a plain import of the
    # check (its kinds and formats) does not need.
    from torchrl_cvae.analysis.results_numbers import declared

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
            print(f"{item.page}\t{kind}\t{squash(text)[:70]}\t{note}")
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
            "torchrl_cvae/analysis/results_numbers/declared/ (a Table, a Quote, or an "
            "Unchecked with its reason).",
            file=sys.stderr,
        )
    return 1 if (problems and args.check) else 0
