"""The learning-unchanged check of stacked seeds (``results/paper150_inverted_pendulum_10seeds``).

Its record compares the five seeds of ``cvae_mbpo`` run in one process with the committed
single-seed runs of the same seeds; the numbers are recomputed from both sets of runs (the IQM's
interval from the aggregate's ``iqm.csv``).
"""

from __future__ import annotations

import pandas as pd

from torchrl_cvae.analysis.results_numbers import Files, Quote, Scope, Unchecked, f1, f2, steps
from torchrl_cvae.analysis.results_numbers.declared.common import (
    IP,
    at,
    first_reaching,
    intervals_overlap,
    iqm,
    iqm_step,
    threshold,
)

STACKED = "results/paper150_inverted_pendulum_10seeds"
RECORD = f"{STACKED}/README.md"
AGGREGATE = f"{STACKED}/aggregate_stacked_cvae_mbpo"
SINGLE_LABEL, STACKED_LABEL = "cvae_mbpo", "cvae_mbpo:stacked"


def _runs(f: Files) -> pd.DataFrame:
    """Seeds 0-4 of ``cvae_mbpo``, single-seed and stacked (labelled as the aggregate does)."""

    def load():
        single = f.runs(f"{IP}/runs/cvae_mbpo", seeds=(0, 1, 2, 3, 4))
        stacked = f.runs(f"{STACKED}/runs/cvae_mbpo").assign(algorithm=STACKED_LABEL)
        return pd.concat([single, stacked], ignore_index=True)

    return f.cached(("stacked_vs_single",), load)


def _iqms(f: Files, fraction: float) -> list[str]:
    parts = []
    for label in (SINGLE_LABEL, STACKED_LABEL):
        parts += [f2(x) for x in iqm(f, _runs(f), AGGREGATE, label, fraction)]
    return parts


def _overlap(f: Files, fraction: float) -> bool:
    a, b = (iqm(f, _runs(f), AGGREGATE, label, fraction) for label in (SINGLE_LABEL, STACKED_LABEL))
    return intervals_overlap(a, b)


def _firsts(f: Files, label: str) -> list[float]:
    return sorted(first_reaching(_runs(f), label, threshold("inverted_pendulum")).values())


def declared() -> list:
    def reached(f):
        stacked, single = _firsts(f, STACKED_LABEL), _firsts(f, SINGLE_LABEL)
        return [
            steps(threshold("inverted_pendulum")),
            steps(stacked[-1]),
            steps(pd.Series(stacked).median()),
            steps(single[0]),
            steps(single[-1]),
            steps(pd.Series(single).median()),
            steps(5000),
            f1(at(_runs(f), STACKED_LABEL, 5000).min()),
        ]

    return [
        Quote(
            RECORD,
            "at 2,500 env steps 0.31 (0.04 to 0.66) for the single-seed runs and 0.77 (0.40 to "
            "0.99) stacked; at 5,000, 1.00 (1.00 to 1.00) and 1.00 (0.33 to 1.00).",
            lambda f: [
                iqm_step(_runs(f), 0.5),
                *_iqms(f, 0.5),
                iqm_step(_runs(f), 1.0),
                *_iqms(f, 1.0),
            ],
            source="aggregate_stacked_cvae_mbpo/iqm.csv and the runs",
            holds=lambda f: _overlap(f, 0.5) and _overlap(f, 1.0),
        ),
        Quote(
            RECORD,
            "reached 140 sooner**: every stacked seed by 3,000 env steps (median 2,500), the "
            "single-seed runs at 2,750 to 4,000 (median 3,750). At 5,000 one stacked seed had "
            "fallen back to 97.6.",
            reached,
            source="the runs' metrics.csv",
            holds=lambda f: (
                pd.Series(_firsts(f, STACKED_LABEL)).median()
                < pd.Series(_firsts(f, SINGLE_LABEL)).median()
                and (at(_runs(f), STACKED_LABEL, 5000) < threshold("inverted_pendulum")).sum() == 1
            ),
        ),
        Unchecked(
            RECORD,
            "and another CPU (AVX-512)",
            "the name of a CPU's instruction set, not a result",
        ),
    ]


def scopes() -> list[Scope]:
    return [Scope(RECORD, sections=("Learning unchanged",), kinds=("bullets",))]
