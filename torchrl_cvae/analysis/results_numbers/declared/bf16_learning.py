"""The learning-unchanged check of bf16 (``results/paper150_bf16``).

Its record compares runs in bf16 with committed float32 runs of the same task and algorithm by a
rule stated before the runs (:mod:`torchrl_cvae.analysis.same_learning`). The numbers are
recomputed here from both sets of runs: the steps to the threshold and the test by scipy
directly, the IQM's interval from the aggregate's ``iqm.csv``.
"""

from __future__ import annotations

import pandas as pd
from scipy import stats

from torchrl_cvae.analysis.results_numbers import GIVEN, Files, Quote, Scope, f1, f2, steps
from torchrl_cvae.analysis.results_numbers.declared.common import (
    at,
    first_reaching,
    intervals_overlap,
    iqm,
    threshold,
)

__all__ = ["declared", "scopes"]

EXP = "results/paper150_bf16"
RECORD = f"{EXP}/README.md"
FP32 = {
    "inverted_pendulum": "results/paper150_inverted_pendulum_10seeds/runs",
    "hopper": "results/paper150_hopper/runs",
}
#: Hopper's metric: the mean evaluation return from this env step on (after the random phase).
HOPPER_FROM = 5250


def _runs(f: Files, task: str, algorithm: str) -> pd.DataFrame:
    """Both sides, labelled as the aggregate labels them: ``<algorithm>:bf16`` and ``:fp32``."""

    def load():
        bf16 = f.runs(f"{EXP}/runs/{task}/{algorithm}")
        fp32 = f.runs(f"{FP32[task]}/{algorithm}")
        sides = [bf16.assign(algorithm=f"{algorithm}:bf16")]
        sides.append(fp32.assign(algorithm=f"{algorithm}:fp32"))
        return pd.concat(sides, ignore_index=True)

    return f.cached(("bf16_vs_fp32", task, algorithm), load)


def _firsts(f: Files, task: str, algorithm: str, side: str) -> list[float]:
    """Each seed's env steps to the threshold (every seed here reaches it; see ``reached``)."""
    runs = _runs(f, task, algorithm)
    return sorted(first_reaching(runs, f"{algorithm}:{side}", threshold(task)).values())


def _ranges(f: Files, task: str, algorithm: str) -> list[str]:
    out = []
    for side in ("bf16", "fp32"):
        firsts = _firsts(f, task, algorithm, side)
        out += [steps(firsts[0]), steps(firsts[-1]), steps(pd.Series(firsts).median())]
    return out


def _all_reached(f: Files, task: str, algorithm: str) -> bool:
    runs = _runs(f, task, algorithm)
    return all(
        len(_firsts(f, task, algorithm, side))
        == runs[runs.algorithm == f"{algorithm}:{side}"].seed.nunique()
        for side in ("bf16", "fp32")
    )


def _p(f: Files, task: str, algorithm: str) -> float:
    bf16, fp32 = (_firsts(f, task, algorithm, side) for side in ("bf16", "fp32"))
    return float(stats.mannwhitneyu(bf16, fp32, alternative="two-sided").pvalue)


def _mean_from(f: Files, task: str, algorithm: str, side: str, first: int = 500) -> str:
    runs = _runs(f, task, algorithm)
    rows = runs[(runs.algorithm == f"{algorithm}:{side}") & (runs.env_steps >= first)]
    return f1(rows.groupby("env_steps")["return"].mean().mean())


def _iqms(f: Files, task: str, algorithm: str, fraction: float) -> list[tuple]:
    aggregate = f"{EXP}/aggregate_{task}_{algorithm}"
    return [
        iqm(f, _runs(f, task, algorithm), aggregate, f"{algorithm}:{side}", fraction)
        for side in ("bf16", "fp32")
    ]


def _iqm_parts(f: Files, task: str, algorithm: str) -> list[object]:
    parts: list[object] = []
    for fraction in (0.5, 1.0):
        parts.append(GIVEN)  # the step: half the budget, the budget
        for triple in _iqms(f, task, algorithm, fraction):
            parts += [f2(x) for x in triple]
    return parts


def _wall(f: Files, task: str, algorithm: str, side: str) -> list[str]:
    runs = _runs(f, task, algorithm)
    last = runs[runs.algorithm == f"{algorithm}:{side}"].groupby("seed")["wall_time"].max()
    return [f"{last.min():,.0f}", f"{last.max():,.0f}"]


def _steps_test_mean(algorithm: str, steps_text: str, test_text: str, mean_text: str) -> list:
    """The three quotes every InvertedPendulum result has: the steps to the threshold on both
    sides (each "140" in ``steps_text`` given), the test, and the mean return from 500 on."""
    task = "inverted_pendulum"
    return [
        Quote(
            RECORD,
            steps_text,
            lambda f: [*[GIVEN] * steps_text.count("140"), *_ranges(f, task, algorithm)],
            why="140: the threshold",
            holds=lambda f: _all_reached(f, task, algorithm),
        ),
        Quote(
            RECORD,
            test_text,
            lambda f: [f2(_p(f, task, algorithm))],
            holds=lambda f: _p(f, task, algorithm) > 0.05,
        ),
        Quote(
            RECORD,
            mean_text,
            lambda f: [
                GIVEN,
                GIVEN,
                *(_mean_from(f, task, algorithm, s) for s in ("bf16", "fp32")),
            ],
            why="500 and 5,000: the evaluations the rule names",
        ),
    ]


def _pendulum_iqms(algorithm: str, text: str) -> Quote:
    """An InvertedPendulum IQM bullet: both sides' IQM and interval at 2,500 and 5,000 env steps,
    whose intervals overlap at both."""
    task = "inverted_pendulum"
    return Quote(
        RECORD,
        text,
        lambda f: _iqm_parts(f, task, algorithm),
        why="2,500 and 5,000: half the budget and the budget",
        holds=lambda f: all(intervals_overlap(*_iqms(f, task, algorithm, x)) for x in (0.5, 1)),
    )


def _pendulum_wall(algorithm: str, text: str) -> Quote:
    """An InvertedPendulum wall-time bullet: the bf16 seeds' range of wall times, then float32's."""
    task = "inverted_pendulum"
    return Quote(
        RECORD,
        text,
        lambda f: [*_wall(f, task, algorithm, "bf16"), *_wall(f, task, algorithm, "fp32")],
    )


def _pendulum(algorithm: str) -> list:
    task = "inverted_pendulum"
    return [
        *_steps_test_mean(
            algorithm,
            "**Steps to 140 are alike on both sides.** In bf16 the seeds reach 140 at 1,750 to "
            "3,750 env steps (median 3,000); in float32 at 2,250 to 4,250 (median 2,750).",
            "**The test does not reject: p = 1.00.**",
            "The mean return over the evaluations from 500 to 5,000 env steps is 105.6 in bf16 "
            "and 103.5\n    in float32.",
        ),
        _pendulum_iqms(
            algorithm,
            "At 2,500 env steps the IQM is 0.48 (0.23 to 0.82) in bf16 and\n    0.71 (0.38 to "
            "0.97) in float32; at 5,000 it is 1.00 (1.00 to 1.00) and 1.00 (0.67 to 1.00).",
        ),
        Quote(
            RECORD,
            "At 5,000 env steps every bf16 seed is at 150, and two float32 seeds have fallen back "
            "below\n    140.",
            lambda f: [GIVEN, GIVEN, GIVEN],
            why="5,000: the budget; 150: the episode's most; 140: the threshold",
            holds=lambda f: (
                (at(_runs(f, task, algorithm), f"{algorithm}:bf16", 5000) == 150).all()
                and int((at(_runs(f, task, algorithm), f"{algorithm}:fp32", 5000) < 140).sum()) == 2
            ),
        ),
        _pendulum_wall(
            algorithm,
            "The bf16 seeds' wall times, five seeds a process on a core of its own, are 1,370 to "
            "1,394 s.\n    The float32 seeds' are 4,274 to 5,478 s,",
        ),
    ]


def _hopper_means(f: Files, side: str) -> list[float]:
    """Each seed's mean evaluation return from :data:`HOPPER_FROM` on, sorted."""
    runs = _runs(f, "hopper", "sac")
    rows = runs[(runs.algorithm == f"sac:{side}") & (runs.env_steps >= HOPPER_FROM)]
    return sorted(rows.groupby("seed")["return"].mean())


def _hopper_ranges(f: Files) -> list[str]:
    out = []
    for side in ("bf16", "fp32"):
        means = _hopper_means(f, side)
        out += [f1(means[0]), f1(means[-1]), f1(pd.Series(means).median())]
    return out


def _hopper_p(f: Files) -> float:
    bf16, fp32 = (_hopper_means(f, side) for side in ("bf16", "fp32"))
    return float(stats.mannwhitneyu(bf16, fp32, alternative="two-sided").pvalue)


def _hopper_final(f: Files) -> list[str]:
    out = []
    for side in ("bf16", "fp32"):
        final = at(_runs(f, "hopper", "sac"), f"sac:{side}", 30000)
        out += [f1(final.min()), f1(final.max()), f1(final.mean())]
    return out


def _hopper_iqm_parts(f: Files) -> list[object]:
    """As the Hopper bullet orders them: each side's IQM at half the budget, the step, then at the
    budget, the step."""
    parts: list[object] = []
    for fraction in (0.5, 1.0):
        for triple in _iqms(f, "hopper", "sac", fraction):
            parts += [f2(x) for x in triple]
        parts.append(GIVEN)
    return parts


def _hopper() -> list:
    return [
        Quote(
            RECORD,
            "Over the evaluations from 5,250 to 30,000\n  env steps, the bf16 seeds' means are "
            "230.6 to 304.8 (median 258.5), and the float32 seeds' are\n  229.8 to 270.8 "
            "(median 239.2).",
            lambda f: [GIVEN, GIVEN, *_hopper_ranges(f)],
            why="5,250 and 30,000: the evaluations the rule names",
        ),
        Quote(
            RECORD,
            "**The test does not reject here either: p = 0.22.**",
            lambda f: [f2(_hopper_p(f))],
            holds=lambda f: _hopper_p(f) > 0.05,
        ),
        Quote(
            RECORD,
            "At 30,000 env steps the bf16 seeds return 222.8 to 322.8 (mean 283.0), and the "
            "float32\n    seeds 183.7 to 310.4 (mean 271.3).",
            lambda f: [GIVEN, *_hopper_final(f)],
            why="30,000: the budget",
        ),
        Quote(
            RECORD,
            "The IQM intervals overlap here too: 0.70 (0.25 to 0.93) in bf16 against 0.33 (0.03 "
            "to 0.64) in float32 at 15,000 env steps, and 0.76 (0.36 to 0.96) against 0.75 (0.22 "
            "to 0.89) at 30,000.",
            lambda f: _hopper_iqm_parts(f),
            why="15,000 and 30,000: half the budget and the budget",
            holds=lambda f: all(intervals_overlap(*_iqms(f, "hopper", "sac", x)) for x in (0.5, 1)),
        ),
        Quote(
            RECORD,
            "The five bf16 seeds ran in one process, on a core of its own, in 1,092 to 1,095 s. "
            "The float32\n    seeds ran one a process, on other code and another machine, in 614 "
            "to 6,987 s each,",
            lambda f: [*_wall(f, "hopper", "sac", "bf16"), *_wall(f, "hopper", "sac", "fp32")],
        ),
    ]


def _pendulum_iqm_tie(algorithm: str, text: str) -> Quote:
    """An InvertedPendulum IQM bullet where every seed of both sides is at 150 at the budget: the
    IQM and interval at 2,500 env steps only, whose intervals overlap."""
    task = "inverted_pendulum"

    def tied_at_budget(f: Files) -> bool:
        runs = _runs(f, task, algorithm)
        return all((at(runs, f"{algorithm}:{s}", 5000) == 150).all() for s in ("bf16", "fp32"))

    return Quote(
        RECORD,
        text,
        lambda f: [
            GIVEN,
            *(f2(x) for triple in _iqms(f, task, algorithm, 0.5) for x in triple),
            GIVEN,
            GIVEN,
        ],
        why="2,500: half the budget; 5,000: the budget; 150: the episode's most",
        holds=lambda f: intervals_overlap(*_iqms(f, task, algorithm, 0.5)) and tied_at_budget(f),
    )


def _pendulum_mbpo() -> list:
    algorithm = "mbpo"
    return [
        *_steps_test_mean(
            algorithm,
            "**`mbpo`'s steps to 140 are alike too**: 2,000 to 3,500 env steps in bf16 (median "
            "2,875),\n  2,250 to 3,250 in float32 (median 2,750).",
            "**`mbpo`'s test does not reject: p = 0.82.**",
            "Over the evaluations from 500 to 5,000 env steps, `mbpo`'s mean return is 110.3 in "
            "bf16 and\n    108.6 in float32.",
        ),
        _pendulum_iqm_tie(
            algorithm,
            "Its IQM at 2,500 env steps is 0.59 (0.37 to 0.81) in bf16 against 0.65 (0.41 to "
            "0.92) in\n    float32: the intervals overlap. At 5,000 every seed of both sides is "
            "at 150, a tie,",
        ),
        _pendulum_wall(
            algorithm,
            "`mbpo`'s bf16 seeds ran in 1,335 to 1,393 s each, five seeds a process on a core of "
            "its own;\n    its float32 seeds in 4,303 to 5,223 s,",
        ),
    ]


def _pendulum_no_adapt() -> list:
    """The second round, ``cvae_no_adapt``, decided by the first round's rule."""
    task, algorithm = "inverted_pendulum", "cvae_no_adapt"

    def below_at_budget(f: Files) -> list[object]:
        runs = _runs(f, task, algorithm)
        low = [at(runs, f"{algorithm}:{s}", 5000) for s in ("bf16", "fp32")]
        return [GIVEN, GIVEN, *(f1(x[x < 140].iloc[0]) for x in low)]

    def one_below_each(f: Files) -> bool:
        runs = _runs(f, task, algorithm)
        return all(
            int((at(runs, f"{algorithm}:{s}", 5000) < 140).sum()) == 1 for s in ("bf16", "fp32")
        )

    return [
        *_steps_test_mean(
            algorithm,
            "**`cvae_no_adapt`'s steps to 140 are alike as well**: 1,750 to 4,500 env steps in "
            "bf16\n  (median 3,000), 2,000 to 3,500 in float32 (median 2,875).",
            "**`cvae_no_adapt`'s test does not reject: p = 0.82.**",
            "Over the evaluations from 500 to 5,000 env steps, `cvae_no_adapt`'s mean return is "
            "105.4 in\n    bf16 and 105.1 in float32.",
        ),
        _pendulum_iqms(
            algorithm,
            "Its IQM at 2,500 env steps is 0.54 (0.33 to 0.85) in bf16 against 0.33 (0.15 to "
            "0.66) in\n    float32, and at 5,000 it is 1.00 (0.88 to 1.00) against 1.00 (0.83 to "
            "1.00): the intervals\n    overlap at both.",
        ),
        Quote(
            RECORD,
            "At 5,000 env steps one seed of each side is below 140 (120.2 in bf16, 108.0 in "
            "float32).",
            below_at_budget,
            why="5,000: the budget; 140: the threshold",
            holds=one_below_each,
        ),
        _pendulum_wall(
            algorithm,
            "`cvae_no_adapt`'s bf16 seeds ran in 1,285 to 1,289 s each, five seeds a process on "
            "a core\n    of its own while the Hopper runs were paused; its float32 seeds in 4,118 "
            "to 5,040 s,",
        ),
    ]


def _pendulum_ampo() -> list:
    """The third round, ``ampo``, decided by the first round's rule."""
    algorithm = "ampo"
    return [
        *_steps_test_mean(
            algorithm,
            "**`ampo`'s steps to 140 are alike too**: 2,250 to 3,750 env steps in bf16 (median "
            "2,875),\n  2,250 to 4,000 in float32 (median 3,000).",
            "**`ampo`'s test does not reject: p = 1.00.**",
            "Over the evaluations from 500 to 5,000 env steps, `ampo`'s mean return is 104.8 in "
            "bf16 and\n    106.4 in float32.",
        ),
        _pendulum_iqm_tie(
            algorithm,
            "`ampo`'s IQM at 2,500 env steps is 0.51 (0.33 to 0.69) in bf16 against 0.70 (0.52 to "
            "0.89)\n    in float32: the intervals overlap. At 5,000 every seed of both sides is "
            "at 150, a tie,",
        ),
        _pendulum_wall(
            algorithm,
            "`ampo`'s bf16 seeds ran in 1,209 to 1,253 s each, five seeds a process on a core of "
            "its own\n    while the Hopper runs were paused; its float32 seeds in 3,080 to "
            "3,135 s,",
        ),
    ]


def declared() -> list:
    return [
        *_pendulum("cvae_mbpo"),
        *_pendulum_mbpo(),
        *_hopper(),
        *_pendulum_no_adapt(),
        *_pendulum_ampo(),
    ]


def scopes() -> list[Scope]:
    # The rule is stated before the runs: its numbers are settings, not results.
    return [Scope(RECORD, sections=("Result",), kinds=("bullets",))]
