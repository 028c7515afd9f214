"""InvertedPendulum at ten seeds, every algorithm (``results/paper150_inverted_pendulum_10seeds``,
section "Ten seeds: every algorithm").

The returns table is recomputed from the runs (the IQM's interval from the aggregate's
``iqm.csv``), and the interim readings of claims (a) and (c) on this task from the runs through
:func:`~torchrl_cvae.analysis.interim_rules.interim`, as ``torchrl-cvae-decide --interim`` reads
them.
"""

from __future__ import annotations

import math

import pandas as pd

from torchrl_cvae.analysis.decision_rules import ALPHA, fell_back
from torchrl_cvae.analysis.interim_rules import FAMILY, interim, settles
from torchrl_cvae.analysis.results_numbers import (
    GIVEN,
    Files,
    Quote,
    Scope,
    Table,
    f1,
    integer,
    sig,
    steps,
)
from torchrl_cvae.analysis.results_numbers.declared.common import (
    CLAIM_A,
    CLAIM_C,
    IP,
    at,
    first_reaching,
    ip,
    iqm_text,
    mean_at,
    n_seeds,
    threshold,
)

STACKED = "results/paper150_inverted_pendulum_10seeds"
RECORD = f"{STACKED}/README.md"
SECTION = "Ten seeds: every algorithm"
AGGREGATE = f"{STACKED}/aggregate"
#: This experiment's algorithms at ten seeds; DDPG comes with its three single-seed runs.
TEN = ("cvae_mbpo", "mbpo", "ampo", "cvae_no_adapt", "sac")
ALL = (*TEN, "ddpg")
TASK = "inverted_pendulum"


def ten(f: Files) -> pd.DataFrame:
    """The ten seeds of :data:`TEN` and DDPG's three, as the aggregate and the rules read them."""
    return f.runs(*(f"{STACKED}/runs/{a}" for a in TEN), f"{IP}/runs/ddpg")


def _returns_rows(f: Files) -> dict[str, list[str]]:
    runs, out, bar = ten(f), {}, threshold(TASK)
    for a in ALL:
        end = at(runs, a, 5000)
        firsts = list(first_reaching(runs, a, bar).values())
        reached = [v for v in firsts if math.isfinite(v)]
        median = pd.Series(firsts).median()
        out[a] = [
            *(mean_at(runs, a, s) for s in (1000, 2000, 3000, 4000)),
            f"{f1(end.mean())} ({f1(end.min())}–{f1(end.max())})",
            f"{len(reached)} of {len(firsts)}",
            "never" if math.isinf(median) else steps(median),
            *(iqm_text(f, runs, AGGREGATE, a, x) for x in (0.5, 1.0)),
        ]
    return out


def comparisons(f: Files, claim: str) -> dict:
    """The interim comparisons of ``claim`` on this task, by baseline."""

    def compute():
        comparisons, _ = interim(ten(f), claim, [TASK])
        return {c.other: c for c in comparisons}

    return f.cached(("ten_seeds_interim", claim), compute)


def _settle(f: Files, claim: str, other: str, reverse: bool = False) -> str:
    c = comparisons(f, claim)[other]
    return settles(c.p_reverse if reverse else c.p, FAMILY[claim])


def _interim_rows(f: Files, claim: str) -> dict[str, list[str]]:
    found = comparisons(f, claim).values()
    m = FAMILY[claim]
    return {
        c.other: [
            f"{c.n_method}, {c.n_other}",
            steps(c.median_method),
            steps(c.median_other),
            sig(c.p, 2),
            sig(c.p_reverse, 2),
            settles(c.p, m),
        ]
        for c in found
    }


def _reached(f: Files, algorithm: str) -> int:
    """How many seeds of ``algorithm`` reached the threshold."""
    firsts = first_reaching(ten(f), algorithm, threshold(TASK)).values()
    return sum(math.isfinite(v) for v in firsts)


def _claim_a_bullet(f: Files) -> list[str]:
    found = comparisons(f, "a")
    reverse = [c.p_reverse for c in found.values()]
    return [
        steps(found["mbpo"].median_method),
        integer(threshold(TASK)),
        integer(_reached(f, "sac")),
        integer(found["sac"].n_other),
        sig(min(reverse), 2),
        sig(max(reverse), 2),
    ]


def _claim_c_level(f: Files) -> bool:
    """Neither claim (c)'s test nor its reverse can reject on this task."""
    return all(
        _settle(f, "c", "cvae_no_adapt", reverse=r) == "cannot reject" for r in (False, True)
    )


def _claim_a_holds(f: Files) -> bool:
    found = comparisons(f, "a")
    slower = all(_settle(f, "a", o) == "cannot reject" for o in ("mbpo", "ampo", "ddpg"))
    same = found["mbpo"].median_method == found["mbpo"].median_other
    reverse = all(c.p_reverse > ALPHA for c in found.values())
    return slower and same and reverse and _settle(f, "a", "sac") == "rejects"


def declared() -> list:
    return [
        Table(
            RECORD,
            "| algorithm | at 1,000 | at 2,000 | at 3,000 | at 4,000 | at 5,000 (min–max) | "
            "seeds at 140 | median env steps to 140 | IQM at 2,500 | IQM at 5,000 |",
            _returns_rows,
            "the runs' metrics.csv, intervals from aggregate/iqm.csv",
            section=SECTION,
        ),
        Table(
            RECORD,
            "| claim (a), against | seeds | median env steps to 140, `cvae_mbpo` | the other's | "
            "p | reverse p | settles in the family of 8 |",
            lambda f: _interim_rows(f, "a"),
            "the runs (torchrl-cvae-decide a --interim)",
            section=SECTION,
        ),
        Table(
            RECORD,
            "| claim (c), against | seeds | median env steps to 140, `cvae_mbpo` | the other's | "
            "p | reverse p | settles in the family of 3 |",
            lambda f: _interim_rows(f, "c"),
            "the runs (torchrl-cvae-decide c --interim)",
            section=SECTION,
        ),
        Quote(
            RECORD,
            "CVAE-MBPO is not faster than MBPO (the same median, 2,750 env steps), AMPO or DDPG by "
            "the test. It is faster than SAC, which reaches 140 on 1 seed of 10, and no reverse "
            "test rejects (reverse p 0.62 to 1.0).",
            _claim_a_bullet,
            source="the runs (torchrl-cvae-decide a --interim)",
            holds=_claim_a_holds,
        ),
        Quote(
            RECORD,
            "The two are level (medians 2,750 and 2,875), and neither test rejects.",
            lambda f: [
                steps(comparisons(f, "c")["cvae_no_adapt"].median_method),
                steps(comparisons(f, "c")["cvae_no_adapt"].median_other),
            ],
            source="the runs (torchrl-cvae-decide c --interim)",
            holds=_claim_c_level,
        ),
        Quote(
            RECORD,
            "6 of the 10 seeds of `cvae_mbpo` and 6 of `cvae_no_adapt` fell back below 140 at "
            "some evaluation after first reaching it",
            lambda f: [
                integer(fell_back(ten(f), "cvae_mbpo", TASK)),
                integer(len(first_reaching(ten(f), "cvae_mbpo", threshold(TASK)))),
                integer(fell_back(ten(f), "cvae_no_adapt", TASK)),
                integer(threshold(TASK)),
            ],
            source="the runs' metrics.csv",
        ),
        Quote(
            RECORD,
            "every seed of `mbpo` and `ampo` is at 150 at 5,000 env steps.",
            lambda f: [
                integer(min(at(ten(f), a, 5000).min() for a in ("mbpo", "ampo"))),
                steps(5000),
            ],
            source="the runs' metrics.csv",
            holds=lambda f: all(at(ten(f), a, 5000).nunique() == 1 for a in ("mbpo", "ampo")),
        ),
    ]


def scopes() -> list[Scope]:
    return [Scope(RECORD, sections=(SECTION,), kinds=("tables", "bullets"))]


def _p(claim: str, other: str, reverse: bool = False):
    """A comparison's raw one-sided p (or reverse p) as the pages print it."""

    def value(f: Files) -> str:
        c = comparisons(f, claim)[other]
        return sig(c.p_reverse if reverse else c.p, 2)

    return value


def _cannot_reject(claim: str, *others: str):
    return lambda f: all(_settle(f, claim, o) == "cannot reject" for o in others)


def claim_pages() -> list:
    """The claim pages' sentences that rest on these runs: claim (a)'s verdict and its section
    "The rule so far", claim (c)'s section of that name."""
    return [
        Quote(
            CLAIM_A,
            "AMPO's head start on InvertedPendulum's 3 seeds did not hold at 10. At 10 seeds on "
            "InvertedPendulum the decision rule can no longer give *supported*, whatever Reacher's "
            "10-seed runs give",
            lambda f: [
                integer(n_seeds(ip(f), "ampo")),
                integer(n_seeds(ten(f), "ampo")),
                integer(n_seeds(ten(f), "cvae_mbpo")),
                GIVEN,
            ],
            source="the 5- and 10-seed runs",
            why="Reacher's 10: the number of seeds its experiment is to run, a setting",
            holds=_cannot_reject("a", "mbpo", "ampo", "ddpg"),
        ),
        Quote(
            CLAIM_A,
            "at 10 seeds AMPO's median was 3,000 env steps, CVAE-MBPO's 2,750 (below).",
            lambda f: [
                integer(n_seeds(ten(f), "ampo")),
                steps(comparisons(f, "a")["ampo"].median_other),
                steps(comparisons(f, "a")["ampo"].median_method),
            ],
            source="the 10-seed runs",
        ),
        Quote(
            CLAIM_A,
            "in the rule's Holm family of 8 or any part of it: one-sided p = 0.41, 0.27 and 0.22, "
            "medians of 2,750 env steps to 140 for CVAE-MBPO against 2,750, 3,000 and 5,250 "
            "(DDPG reached 140 on 1 seed of 3).",
            lambda f: [
                integer(FAMILY["a"]),
                *(_p("a", o)(f) for o in ("mbpo", "ampo", "ddpg")),
                steps(comparisons(f, "a")["mbpo"].median_method),
                integer(threshold(TASK)),
                *(steps(comparisons(f, "a")[o].median_other) for o in ("mbpo", "ampo", "ddpg")),
                integer(threshold(TASK)),
                integer(_reached(f, "ddpg")),
                integer(comparisons(f, "a")["ddpg"].n_other),
            ],
            source="the 10-seed runs (torchrl-cvae-decide a --interim)",
            holds=_cannot_reject("a", "mbpo", "ampo", "ddpg"),
        ),
        Quote(
            CLAIM_A,
            "(p = 0.000041 ≤ 0.05 / 8): SAC reached 140 on 1 seed of 10.",
            lambda f: [
                _p("a", "sac")(f),
                GIVEN,
                integer(FAMILY["a"]),
                integer(threshold(TASK)),
                integer(_reached(f, "sac")),
                integer(comparisons(f, "a")["sac"].n_other),
            ],
            source="the 10-seed runs (torchrl-cvae-decide a --interim)",
            why="0.05: the rule's family-wise level",
            holds=lambda f: _settle(f, "a", "sac") == "rejects",
        ),
        Quote(
            CLAIM_A,
            "the reverse tests give p = 0.62 to 1.0.",
            lambda f: [
                sig(min(c.p_reverse for c in comparisons(f, "a").values()), 2),
                sig(max(c.p_reverse for c in comparisons(f, "a").values()), 2),
            ],
            source="the 10-seed runs (torchrl-cvae-decide a --interim)",
        ),
        Quote(
            CLAIM_C,
            "medians of 2,750 and 2,875 env steps to 140 with and without adaptation; the "
            "one-sided test gives p = 0.59, the reverse test 0.44, so neither can reject in the "
            "rule's Holm family of 3",
            lambda f: [
                steps(comparisons(f, "c")["cvae_no_adapt"].median_method),
                steps(comparisons(f, "c")["cvae_no_adapt"].median_other),
                integer(threshold(TASK)),
                _p("c", "cvae_no_adapt")(f),
                _p("c", "cvae_no_adapt", reverse=True)(f),
                integer(FAMILY["c"]),
            ],
            source="the 10-seed runs (torchrl-cvae-decide c --interim)",
            holds=_claim_c_level,
        ),
        Quote(
            CLAIM_C,
            "6 of the 10 seeds with adaptation and 6 of the 10 without fell back below 140",
            lambda f: [
                integer(fell_back(ten(f), "cvae_mbpo", TASK)),
                integer(n_seeds(ten(f), "cvae_mbpo")),
                integer(fell_back(ten(f), "cvae_no_adapt", TASK)),
                integer(n_seeds(ten(f), "cvae_no_adapt")),
                integer(threshold(TASK)),
            ],
            source="the 10-seed runs' metrics.csv",
        ),
    ]
