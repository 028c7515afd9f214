"""Every number of the results pages, recomputed from the committed files.

    python -m torchrl_cvae.analysis.results_numbers --check       # fails listing every mismatch
    python -m torchrl_cvae.analysis.results_numbers --list        # what is declared, and how

The results pages (``docs/results/*.md``, the calibration and gating sections of
``docs/beyond-the-paper.md``, the results tables of ``docs/algorithms/*.md``, the verdict table of
``README.md``) quote numbers that come from the runs' ``metrics.csv`` files and from the
aggregate, figure, calibration and benchmark files beside them. This package holds,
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

from torchrl_cvae.analysis.results_numbers.checker import check
from torchrl_cvae.analysis.results_numbers.cli import declarations, main
from torchrl_cvae.analysis.results_numbers.files import Files
from torchrl_cvae.analysis.results_numbers.formats import f1, f2, f3, integer, sig, steps
from torchrl_cvae.analysis.results_numbers.items import (
    GIVEN,
    ROOT,
    Problem,
    Quote,
    Scope,
    Table,
    Unchecked,
)
from torchrl_cvae.analysis.results_numbers.markdown import numbers

__all__ = [
    "GIVEN",
    "ROOT",
    "Files",
    "Problem",
    "Quote",
    "Scope",
    "Table",
    "Unchecked",
    "check",
    "declarations",
    "f1",
    "f2",
    "f3",
    "integer",
    "main",
    "numbers",
    "sig",
    "steps",
]
