"""Numbers in markdown text, and the regions (tables, verdict, bullets) of a page."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

# ---------------------------------------------------------------------------------------------
# Numbers in markdown text

NUMBER = re.compile(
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


def number_spans(text: str) -> list[tuple[int, int, str]]:
    return [(m.start(), m.end(), m.group(0)) for m in NUMBER.finditer(_masked(text))]


def numbers(text: str) -> list[str]:
    """The numbers of a piece of markdown, in order, as written (``3,550``, ``−13.7``,
    ``0.84``), without those the module docstring puts out of scope.

    >>> numbers("3,550 against `seed4` and −13.7 (Fig. 9, seed 4), 0.23–0.33×")
    ['3,550', '−13.7', '0.23', '0.33']
    """
    return [n for _, _, n in number_spans(text)]


def same_number(a: str, b: str) -> bool:
    return a.replace("−", "-") == b.replace("−", "-")


def squash(text: str) -> str:
    return re.sub(r"\s+", " ", text).strip()


# ---------------------------------------------------------------------------------------------
# Pages: regions (tables, verdict, bullets) by section


@dataclass
class Region:
    kind: str
    section: str
    text: str  # whitespace squashed
    rows: list[list[str]] = field(default_factory=list)  # tables only


def _split_row(line: str) -> list[str]:
    cells = re.split(r"(?<!\\)\|", line.strip().strip("|"))
    return [c.strip() for c in cells]


def page_regions(markdown: str) -> list[Region]:
    """The tables, **Verdict.** paragraphs and bullet items of a page, outside code blocks, each
    with the heading it sits under."""
    out: list[Region] = []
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
            out.append(Region("tables", section, squash(block[0]), rows))
            continue
        if line.startswith("**Verdict.**"):
            block = [line]
            i += 1
            while i < len(lines) and lines[i].strip():
                block.append(lines[i])
                i += 1
            out.append(Region("verdict", section, squash(" ".join(block))))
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
            out.append(Region("bullets", section, squash(" ".join(block))))
            continue
        i += 1
    return out


def quotable_text(markdown: str) -> str:
    """The page without its code blocks, whitespace squashed (what quotes are matched against)."""
    return squash(re.sub(r"^\s*```.*?^\s*```", " ", markdown, flags=re.DOTALL | re.MULTILINE))


def cell_key(cell: str) -> str:
    return cell.replace("`", "").replace("**", "").strip()
