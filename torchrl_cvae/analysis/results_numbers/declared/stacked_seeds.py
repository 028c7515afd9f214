"""The learning-unchanged check of stacked seeds (``results/paper150_inverted_pendulum_10seeds``).

Its record compares the five seeds of ``cvae_mbpo`` run in one process with the committed
single-seed runs of the same seeds; the numbers are recomputed from both sets of runs (the IQM's
interval from the aggregate's ``iqm.csv``).
"""

from __future__ import annotations

from dataclasses import dataclass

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


@dataclass(frozen=True)
class Check:
    """One learning-unchanged comparison: seeds 0-4 of ``algorithm`` one per process (the runs
    under ``single``, labelled ``single_label`` as the aggregate labels them) against the same
    seeds stacked in one process (``runs/<algorithm>`` of this experiment), the aggregate's
    folder ``aggregate``."""

    algorithm: str
    single: str
    single_label: str
    aggregate: str

    @property
    def stacked_label(self) -> str:
        return f"{self.algorithm}:stacked"


#: Against the committed single-seed runs (other code, another CPU), and the control: the same
#: seeds one per process on this code and CPU (``runs_single/``).
CVAE_MBPO = Check(
    "cvae_mbpo", f"{IP}/runs/cvae_mbpo", "cvae_mbpo", f"{STACKED}/aggregate_stacked_cvae_mbpo"
)
CONTROL = Check(
    "cvae_mbpo",
    f"{STACKED}/runs_single/cvae_mbpo",
    "cvae_mbpo:single",
    f"{STACKED}/aggregate_stacked_cvae_mbpo_control",
)
MBPO = Check("mbpo", f"{IP}/runs/mbpo", "mbpo", f"{STACKED}/aggregate_stacked_mbpo")
SAC = Check("sac", f"{IP}/runs/sac", "sac", f"{STACKED}/aggregate_stacked_sac")


def _runs(f: Files, check: Check) -> pd.DataFrame:
    """Seeds 0-4 of the check's algorithm, single-seed and stacked, labelled as its aggregate."""

    def load():
        single = f.runs(check.single, seeds=(0, 1, 2, 3, 4))
        if check.single_label != check.algorithm:
            single = single.assign(algorithm=check.single_label)
        stacked = f.runs(f"{STACKED}/runs/{check.algorithm}", seeds=(0, 1, 2, 3, 4))
        return pd.concat([single, stacked.assign(algorithm=check.stacked_label)], ignore_index=True)

    return f.cached(("stacked_vs_single", check), load)


def _iqms(f: Files, check: Check, fraction: float) -> list[str]:
    parts = []
    for label in (check.single_label, check.stacked_label):
        parts += [f2(x) for x in iqm(f, _runs(f, check), check.aggregate, label, fraction)]
    return parts


def _overlap(f: Files, check: Check, fraction: float) -> bool:
    a, b = (
        iqm(f, _runs(f, check), check.aggregate, label, fraction)
        for label in (check.single_label, check.stacked_label)
    )
    return intervals_overlap(a, b)


def _firsts(f: Files, check: Check, label: str) -> list[float]:
    return sorted(first_reaching(_runs(f, check), label, threshold("inverted_pendulum")).values())


def _iqm_parts(check: Check):
    """The IQM quote's numbers: at half and at the full budget, single-seed then stacked."""
    return lambda f: [
        iqm_step(_runs(f, check), 0.5),
        *_iqms(f, check, 0.5),
        iqm_step(_runs(f, check), 1.0),
        *_iqms(f, check, 1.0),
    ]


def _both_overlap(check: Check):
    return lambda f: _overlap(f, check, 0.5) and _overlap(f, check, 1.0)


def _median_first(f: Files, check: Check, label: str) -> float:
    return pd.Series(_firsts(f, check, label)).median()


def _fallen_back(f: Files, check: Check, label: str) -> int:
    """How many seeds of ``label`` end below the threshold at 5,000 env steps."""
    return int((at(_runs(f, check), label, 5000) < threshold("inverted_pendulum")).sum())


def declared() -> list:
    check = CVAE_MBPO

    def reached(f):
        stacked = _firsts(f, check, check.stacked_label)
        single = _firsts(f, check, check.single_label)
        return [
            steps(threshold("inverted_pendulum")),
            steps(stacked[-1]),
            steps(pd.Series(stacked).median()),
            steps(single[0]),
            steps(single[-1]),
            steps(pd.Series(single).median()),
            steps(5000),
            f1(at(_runs(f, check), check.stacked_label, 5000).min()),
        ]

    return [
        Quote(
            RECORD,
            "at 2,500 env steps 0.31 (0.04 to 0.66) for the single-seed runs and 0.77 (0.40 to "
            "0.99) stacked; at 5,000, 1.00 (1.00 to 1.00) and 1.00 (0.33 to 1.00).",
            _iqm_parts(check),
            source="aggregate_stacked_cvae_mbpo/iqm.csv and the runs",
            holds=_both_overlap(check),
        ),
        Quote(
            RECORD,
            "reached 140 sooner**: every stacked seed by 3,000 env steps (median 2,500), the "
            "single-seed runs at 2,750 to 4,000 (median 3,750). At 5,000 one stacked seed had "
            "fallen back to 97.6.",
            reached,
            source="the runs' metrics.csv",
            holds=lambda f: (
                _median_first(f, check, check.stacked_label)
                < _median_first(f, check, check.single_label)
                and _fallen_back(f, check, check.stacked_label) == 1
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
