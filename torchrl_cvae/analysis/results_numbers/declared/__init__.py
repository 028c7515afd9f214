"""The declared numbers of the results pages (see :mod:`torchrl_cvae.analysis.results_numbers`).

Each entry quotes a page and says how its numbers are recomputed from the committed files. The
values are computed here from the runs and the files the scripts wrote; a page's text is never an
input. A number that is an input of the experiment (a threshold, a hyper-parameter, a step at
which a table is read) is either computed from the files too (the threshold of the aggregate, the
number of seeds) or marked :data:`GIVEN` with the reason.

One module a page or section: ``claim_a``, ``claim_c``, ``claim_d``, ``claim_e`` (the claim pages),
``verdicts`` (the verdict tables of the results index and the README), ``calibration``, ``gating``
and ``efficiency`` (``docs/beyond-the-paper.md`` and ``docs/results/efficiency.md``),
``algorithm_pages`` (``docs/algorithms/``), ``records`` (the run tables of ``results/*/README.md``),
``planning``, ``benchmarks``, ``bf16_speed`` (bf16 on a CPU that multiplies it), ``bf16_learning`` (the learning-unchanged
check of bf16), ``stacked_seeds`` (the learning-unchanged check of stacked seeds)
and ``ten_seeds`` (InvertedPendulum at ten seeds); ``common`` holds the queries of the runs they
share. Each has a ``declared()``; :data:`DECLARED` lists them in that order.
"""

from __future__ import annotations

from torchrl_cvae.analysis.results_numbers import Scope
from torchrl_cvae.analysis.results_numbers.declared import (
    algorithm_pages,
    benchmarks,
    bf16_learning,
    bf16_speed,
    calibration,
    claim_a,
    claim_c,
    claim_d,
    claim_e,
    efficiency,
    gating,
    planning,
    records,
    stacked_seeds,
    ten_seeds,
    verdicts,
)
from torchrl_cvae.analysis.results_numbers.declared.algorithm_pages import ALGORITHMS
from torchrl_cvae.analysis.results_numbers.declared.common import (
    BEYOND,
    CLAIM_A,
    CLAIM_C,
    CLAIM_D,
    CLAIM_E,
    INDEX,
    README,
    SIX,
)
from torchrl_cvae.analysis.results_numbers.declared.efficiency import EFFICIENCY
from torchrl_cvae.analysis.results_numbers.declared.records import RECORDS

__all__ = ["DECLARED", "SCOPES"]

DECLARED: list = [
    *claim_a.declared(),
    *claim_c.declared(),
    *claim_d.declared(),
    *claim_e.declared(),
    *calibration.declared(),
    *efficiency.declared(),
    *gating.declared(),
    *algorithm_pages.declared(),
    *records.declared(),
    *verdicts.declared(),
    *planning.declared(),
    *benchmarks.declared(),
    *bf16_speed.declared(),
    *bf16_learning.declared(),
    *stacked_seeds.declared(),
    *ten_seeds.declared(),
    *ten_seeds.claim_pages(),
]

SCOPES: list[Scope] = [
    Scope(CLAIM_A, skip_sections=("Decision rule",)),
    Scope(CLAIM_C, skip_sections=("Decision rule",)),
    Scope(CLAIM_D),
    Scope(CLAIM_E, skip_sections=("Decision rule",)),
    Scope(INDEX, sections=("Verdicts",), kinds=("tables",)),
    Scope(README, sections=("Results: the paper's claims",), kinds=("tables",)),
    Scope(BEYOND, sections=("What the gate costs", "Calibration, ", "Across the three tasks")),
    Scope(EFFICIENCY),
    Scope(BEYOND, sections=("Gated rollouts against ungated ones",)),
    *(Scope(f"{ALGORITHMS}/{a}.md", sections=("Results",), kinds=("tables",)) for a in SIX),
    Scope(f"{ALGORITHMS}/index.md", sections=("Results at a glance",), kinds=("tables",)),
    *(Scope(f"{e}/README.md", sections=("Runs",), kinds=("tables",)) for e in RECORDS),
    *planning.scopes(),
    *benchmarks.scopes(),
    *bf16_speed.scopes(),
    *bf16_learning.scopes(),
    *stacked_seeds.scopes(),
    *ten_seeds.scopes(),
]
