"""The declaration kinds of the number check: a table, a quote, a span left unchecked."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # a Files reads ROOT from here
    from torchrl_cvae.analysis.results_numbers.files import Files


ROOT = Path(__file__).resolve().parents[3]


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
