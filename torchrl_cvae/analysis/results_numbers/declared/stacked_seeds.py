"""The learning-unchanged check of stacked seeds (``results/paper150_inverted_pendulum_10seeds``).

Its record compares the five seeds of ``cvae_mbpo`` run in one process with the committed
single-seed runs of the same seeds; the numbers are recomputed from both sets of runs (the IQM's
interval from the aggregate's ``iqm.csv``).
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd
from scipy import stats

from torchrl_cvae.analysis.results_numbers import (
    GIVEN,
    Files,
    Quote,
    Scope,
    Unchecked,
    f1,
    f2,
    steps,
)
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
    """One learning-unchanged comparison: ``seeds`` of ``algorithm`` one per process (the runs
    under ``single``, labelled ``single_label`` as the aggregate labels them) against the same
    seeds stacked in one process (``runs/<algorithm>`` of this experiment), the aggregate's
    folder ``aggregate``."""

    algorithm: str
    single: str
    single_label: str
    aggregate: str
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)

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
#: The control replicated on seeds 5-9 (its rule stated in the page before the runs), and the
#: two sides' ten seeds together (reported beside it).
REPLICATION = Check(
    "cvae_mbpo",
    f"{STACKED}/runs_single/cvae_mbpo",
    "cvae_mbpo:single",
    f"{STACKED}/aggregate_stacked_cvae_mbpo_control_5_9",
    seeds=(5, 6, 7, 8, 9),
)
CONTROL_10 = Check(
    "cvae_mbpo",
    f"{STACKED}/runs_single/cvae_mbpo",
    "cvae_mbpo:single",
    "",  # no aggregate: only the test is quoted
    seeds=tuple(range(10)),
)
MBPO = Check("mbpo", f"{IP}/runs/mbpo", "mbpo", f"{STACKED}/aggregate_stacked_mbpo")
SAC = Check("sac", f"{IP}/runs/sac", "sac", f"{STACKED}/aggregate_stacked_sac")


def _runs(f: Files, check: Check) -> pd.DataFrame:
    """The check's seeds of its algorithm, single-seed and stacked, labelled as its aggregate."""

    def load():
        single = f.runs(check.single, seeds=check.seeds)
        if check.single_label != check.algorithm:
            single = single.assign(algorithm=check.single_label)
        stacked = f.runs(f"{STACKED}/runs/{check.algorithm}", seeds=check.seeds)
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


def _mean_from(f: Files, check: Check, label: str, first: int = 500) -> str:
    """The mean, over the evaluations from ``first`` env steps on, of the mean over seeds."""
    runs = _runs(f, check)
    rows = runs[(runs.algorithm == label) & (runs.env_steps >= first)]
    return f1(rows.groupby("env_steps")["return"].mean().mean())


def _means_from(f: Files, check: Check) -> list[str]:
    """:func:`_mean_from` of the single-seed runs, then of the stacked ones."""
    return [_mean_from(f, check, label) for label in (check.single_label, check.stacked_label)]


def _mwu_less(f: Files, check: Check) -> float:
    """One-sided Mann-Whitney p of the stacked seeds' steps to threshold being lower."""
    stacked = _firsts(f, check, check.stacked_label)
    single = _firsts(f, check, check.single_label)
    return float(stats.mannwhitneyu(stacked, single, alternative="less").pvalue)


def _ranges(f: Files, check: Check) -> list[str]:
    """Stacked then single: first and last seed to reach the threshold, and the median."""
    out = []
    for label in (check.stacked_label, check.single_label):
        firsts = _firsts(f, check, label)
        out += [steps(firsts[0]), steps(firsts[-1]), steps(pd.Series(firsts).median())]
    return out


DIVERGENCE = "investigations/results/stacked_update_divergence.json"


def _drift_values(f: Files, name: str) -> list[float]:
    """``name``'s relative distance to the eager single updater after 200 and 400 updates."""
    rows = {row["updates"]: row for row in f.json(DIVERGENCE)["results"]}
    return [rows[n][name] for n in (200, 400)]


def _drift(f: Files, name: str) -> tuple[str, str]:
    """As printed: the drift after 200 updates in percent (two decimals), after 400 (one)."""
    at_200, at_400 = _drift_values(f, name)
    return f"{100 * at_200:.2f}", f"{100 * at_400:.1f}"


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
        Quote(
            RECORD,
            "reached 140 as late as the committed runs**: at 3,500 to 4,000 env steps (median "
            "3,750), and every stacked seed sooner, at 2,250 to 3,000. A one-sided Mann-Whitney "
            "test of the two sets of five gives p = 0.006",
            lambda f: [
                steps(threshold("inverted_pendulum")),
                *_ranges(f, CONTROL)[3:],
                *_ranges(f, CONTROL)[:2],
                f"{_mwu_less(f, CONTROL):.3f}",
            ],
            source="runs_single/ and runs/ (their metrics.csv)",
            holds=lambda f: (
                max(_firsts(f, CONTROL, CONTROL.stacked_label))
                < min(_firsts(f, CONTROL, CONTROL.single_label))
                and _median_first(f, CONTROL, CONTROL.single_label)
                == _median_first(f, CVAE_MBPO, CVAE_MBPO.single_label)
            ),
        ),
        Quote(
            RECORD,
            "at 2,500 env steps 0.17 (0.03 to 0.53) for the control and 0.75 (0.35 to 0.98) "
            "stacked, at 5,000 1.00 (1.00 to 1.00) and 1.00 (0.33 to 1.00).",
            _iqm_parts(CONTROL),
            source="aggregate_stacked_cvae_mbpo_control/iqm.csv and the runs",
            holds=_both_overlap(CONTROL),
        ),
        Quote(
            RECORD,
            "The mean return over the evaluations from 500 to 5,000 env steps is 95.5 for the "
            "control and 105.2 stacked.",
            lambda f: [
                GIVEN,
                GIVEN,
                *_means_from(f, CONTROL),
            ],
            source="the runs' metrics.csv",
            why="500 and 5,000: the span averaged over (after the random phase, the budget)",
        ),
        Quote(
            RECORD,
            "(256 × 256 networks, batch 256) a seed's stacked parameters drift from its own "
            "updater's exactly as that updater's drift when each of its initial weights is changed "
            "by a relative `1e-8`: by 0.55 % after 200 updates and 2.3 % after 400, against 0.55 % "
            "and 2.3 %",
            lambda f: [
                GIVEN,
                GIVEN,
                GIVEN,
                _drift(f, "stacked_eager")[0],
                GIVEN,
                _drift(f, "stacked_eager")[1],
                GIVEN,
                *_drift(f, "single_perturbed"),
            ],
            source="investigations/results/stacked_update_divergence.json",
            why="the sizes and the update counts (200, 400) are the investigation's settings",
            holds=lambda f: all(
                abs(a - b) <= 0.05 * b
                for a, b in zip(
                    _drift_values(f, "stacked_eager"), _drift_values(f, "single_perturbed")
                )
            ),
        ),
        Unchecked(
            RECORD,
            "the claims' 10-seed comparisons",
            "the number of seeds the experiment runs, a setting",
        ),
        Quote(
            RECORD,
            "Steps to 140 are the same on both sides**: 2,250 to 4,250 env steps (median 3,000) "
            "stacked, 2,250 to 4,250 (median 3,000) single-seed.",
            lambda f: [steps(threshold("inverted_pendulum")), *_ranges(f, REPLICATION)],
            source="runs_single/ and runs/ (their metrics.csv), seeds 5-9",
        ),
        Quote(
            RECORD,
            "The test does not reject**: p = 0.58. *Not replicated*: the head start of seeds 0-4 "
            "reads as chance, or as an effect too small for five seeds, and the 10-seed "
            "comparisons of stacked runs",
            lambda f: [f"{_mwu_less(f, REPLICATION):.2f}", GIVEN],
            source="runs_single/ and runs/ (their metrics.csv), seeds 5-9",
            why="10: the number of seeds of the claims' comparisons, a setting",
            holds=lambda f: _mwu_less(f, REPLICATION) >= 0.05,  # the rule's alpha
        ),
        Quote(
            RECORD,
            "on all ten seeds of each side the same test gives p = 0.059, the stacked median "
            "2,750 against 3,500; the mean return over the evaluations from 500 to 5,000 env "
            "steps is 101.0 single-seed and 101.9 stacked on seeds 5-9, 98.2 and 103.5 on all ten",
            lambda f: [
                f"{_mwu_less(f, CONTROL_10):.3f}",
                steps(_median_first(f, CONTROL_10, CONTROL_10.stacked_label)),
                steps(_median_first(f, CONTROL_10, CONTROL_10.single_label)),
                GIVEN,
                GIVEN,
                *_means_from(f, REPLICATION),
                *_means_from(f, CONTROL_10),
            ],
            source="runs_single/ and runs/ (their metrics.csv), seeds 0-9",
            why="500 and 5,000: the span averaged over (after the random phase, the budget)",
        ),
        Quote(
            RECORD,
            "reached 140 sooner too**, at 2,500 to 3,250 env steps (median 2,750) against 2,750 "
            "to 3,750 (median 3,500).",
            lambda f: [steps(threshold("inverted_pendulum")), *_ranges(f, MBPO)],
            source="the runs' metrics.csv",
            holds=lambda f: (
                _median_first(f, MBPO, MBPO.stacked_label)
                < _median_first(f, MBPO, MBPO.single_label)
            ),
        ),
        Quote(
            RECORD,
            "The IQM intervals overlap at 2,500 env steps, 0.09 (0.01 to 0.60) single-seed and "
            "0.55 (0.10 to 0.97) stacked; at 5,000 every run of both is at 150, a tie",
            lambda f: [
                iqm_step(_runs(f, MBPO), 0.5),
                *_iqms(f, MBPO, 0.5),
                iqm_step(_runs(f, MBPO), 1.0),
                f"{_runs(f, MBPO).query('env_steps == 5000')['return'].max():.0f}",
            ],
            source="aggregate_stacked_mbpo/iqm.csv and the runs",
            holds=lambda f: (
                _overlap(f, MBPO, 0.5)
                and _runs(f, MBPO).query("env_steps == 5000")["return"].nunique() == 1
            ),
        ),
        Quote(
            RECORD,
            "The IQM intervals overlap at 2,500 env steps, 0.25 (0.01 to 0.38) single-seed and "
            "0.37 (0.10 to 0.91) stacked, and at 5,000, 0.32 (0.02 to 0.95) and 0.17 (0.06 to "
            "0.50).",
            _iqm_parts(SAC),
            source="aggregate_stacked_sac/iqm.csv and the runs",
            holds=_both_overlap(SAC),
        ),
        Quote(
            RECORD,
            "The mean return over the evaluations from 500 to 5,000 env steps is 87.0 for both.",
            lambda f: [GIVEN, GIVEN, _mean_from(f, SAC, SAC.single_label)],
            source="the runs' metrics.csv",
            why="500 and 5,000: the span averaged over (after the random phase, the budget)",
            holds=lambda f: len(set(_means_from(f, SAC))) == 1,
        ),
        Unchecked(
            RECORD,
            "and another CPU (AVX-512)",
            "the name of a CPU's instruction set, not a result",
        ),
    ]


def scopes() -> list[Scope]:
    # The replication's rule is stated before its runs: its numbers are settings, not results.
    rule = ("Learning unchanged? The control again, on seeds 5-9: the rule",)
    return [
        Scope(RECORD, sections=("Learning unchanged",), kinds=("bullets",), skip_sections=rule)
    ]
