"""The verdict tables of ``docs/results/index.md`` and ``README.md``."""

from __future__ import annotations

from torchrl_cvae.analysis.results_numbers import Files, Table, f2, integer, sig
from torchrl_cvae.analysis.results_numbers.declared.claim_e import (
    episodes_within,
    fisher_p,
    radius_cm,
)
from torchrl_cvae.analysis.results_numbers.declared.common import INDEX, README, n_seeds
from torchrl_cvae.analysis.results_numbers.declared.efficiency import rollout_range, training_range
from torchrl_cvae.analysis.results_numbers.declared.ten_seeds import comparisons, ten
from torchrl_cvae.analysis.results_numbers.markdown import cell_key, page_regions, squash


def declared() -> list:
    return [
        _verdict_table(INDEX, "| claim of the paper | verdict here | page |", True),
        _verdict_table(README, "| claim of the paper | verdict here |", False),
    ]


def _verdicts(f: Files, with_page: bool) -> dict[str, list[object]]:
    (a, n), (b, m) = episodes_within(f, "cvae_mbpo"), episodes_within(f, "mbpo")
    rows = {
        "(a)": [
            " ".join(
                [
                    integer(n_seeds(ten(f), "cvae_mbpo")),
                    *(sig(comparisons(f, "a")[o].p, 2) for o in ("mbpo", "ampo", "ddpg")),
                ]
            )
        ],
        "(b)": [""],
        "(c)": [""],
        "(d)": [""],
        "(e)": [f"{a} of {n} {b} of {m} {radius_cm(f)} cm p {f2(fisher_p(f))}"],
        "One": [" ".join([*training_range(f), *rollout_range(f)])],
    }
    return {k: v + ([""] if with_page else []) for k, v in rows.items()}


def _verdict_table(page: str, header: str, with_page: bool) -> Table:
    def rows(f):
        verdicts = _verdicts(f, with_page)
        return {
            claim: verdicts[claim.split()[0] if claim.startswith("(") else "One"]
            for claim in _claims(f, page, header)
        }

    return Table(
        page,
        header,
        rows,
        "claims (a) and (e) and the efficiency verdict, as on their pages (claim (a): its rule at 10 seeds on InvertedPendulum)",
    )


def _claims(f: Files, page: str, header: str) -> list[str]:
    """The first cells of the table of ``page`` under ``header`` (the claims, as written)."""
    for region in page_regions((f.root / page).read_text()):
        if region.kind == "tables" and region.text == squash(header):
            return [cell_key(row[0]) for row in region.rows[1:]]
    return []
