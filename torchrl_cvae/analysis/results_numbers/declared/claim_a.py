"""Claim (a): the CVAE learns faster than the baselines (``docs/results/claim-a.md``)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from torchrl_cvae.analysis.results_numbers import (
    GIVEN,
    Files,
    Quote,
    Table,
    Unchecked,
    f1,
    f2,
    integer,
    steps,
)
from torchrl_cvae.analysis.results_numbers.declared.common import (
    CLAIM_A,
    IP,
    MODEL_BASED,
    MODEL_FREE,
    RE,
    SIX,
    at,
    both,
    first_reaching,
    intervals_overlap,
    ip,
    iqm,
    iqm_parts,
    iqm_step,
    iqm_text,
    mean_at,
    mean_range,
    n_seeds,
    reacher,
    threshold,
)


def _ip_table(f: Files) -> dict[str, list[str]]:
    runs, out = ip(f), {}
    bar = threshold("inverted_pendulum")
    for a in SIX:
        end = at(runs, a, 5000)
        if end.min() == end.max():
            last = f"{f1(end.mean())} (all {len(end)})"
        else:
            last = f"{f1(end.mean())} ({f1(end.min())}–{f1(end.max())})"
        firsts = first_reaching(runs, a, bar)
        if all(math.isinf(v) for v in firsts.values()):
            per_seed, mean = f"never, {len(firsts)} of {len(firsts)}", ""
        else:
            per_seed = " / ".join("never" if math.isinf(v) else steps(v) for v in firsts.values())
            finite = all(math.isfinite(v) for v in firsts.values())
            mean = steps(np.mean(list(firsts.values()))) if finite else ""
        label = a if a not in MODEL_FREE else f"{a} (G = 1)"
        out[label] = [
            *(mean_at(runs, a, s) for s in (1000, 2000, 3000, 4000)),
            last,
            per_seed,
            mean,
        ]
    return out


def _iqm_rows(f: Files, runs, aggregate, algorithms, fractions, label=lambda a: a):
    return {label(a): [iqm_text(f, runs, aggregate, a, x) for x in fractions] for a in algorithms}


def _reacher_table(f: Files) -> dict[str, list[str]]:
    runs, out = reacher(f), {}
    for a in SIX:
        label = a if a not in MODEL_FREE else f"{a} (G = 1)"
        out[label] = [
            *(mean_range(runs, a, s) for s in (5500, 6000, 6500)),
            *(mean_at(runs, a, s) for s in (7000, 7500)),
            iqm_text(f, runs, f"{RE}/aggregate", a),
        ]
    return out


def _model_based_at(f: Files, step: int) -> pd.Series:
    runs = reacher(f)
    return pd.concat([at(runs, a, step) for a in MODEL_BASED])


def _model_free_at(f: Files, step: int) -> pd.Series:
    runs = reacher(f)
    return pd.concat([at(runs, a, step) for a in MODEL_FREE])


def declared() -> list:
    def reached(runs, a):
        return [v for v in first_reaching(runs, a, threshold("inverted_pendulum")).values()]

    return [
        Table(
            CLAIM_A,
            "| algorithm | at 1,000 | at 2,000 | at 3,000 | at 4,000 | at 5,000 | env steps to 140, "
            "per seed | mean |",
            _ip_table,
            "runs' metrics.csv (paper150_inverted_pendulum)",
        ),
        Table(
            CLAIM_A,
            "| algorithm | at 2,500 steps | at 5,000 steps |",
            lambda f: _iqm_rows(f, ip(f), f"{IP}/aggregate", SIX, (0.5, 1.0)),
            "IQM from the runs, intervals from aggregate/iqm.csv",
        ),
        Quote(
            CLAIM_A,
            "3,550 against 3,350 env steps to 140 on average over 5 seeds, overlapping IQM "
            "intervals at 2,500 steps (0.31 [0.04, 0.66] against 0.39 [0.33, 0.73]), both at 150 "
            "on every seed by 5,000.",
            lambda f: [
                steps(np.mean(reached(ip(f), "cvae_mbpo"))),
                steps(np.mean(reached(ip(f), "mbpo"))),
                integer(threshold("inverted_pendulum")),
                integer(min(n_seeds(ip(f), "cvae_mbpo"), n_seeds(ip(f), "mbpo"))),
                iqm_step(ip(f), 0.5),
                *iqm_parts(f, ip(f), f"{IP}/aggregate", "cvae_mbpo", 0.5),
                *iqm_parts(f, ip(f), f"{IP}/aggregate", "mbpo", 0.5),
                integer(min(at(ip(f), "cvae_mbpo", 5000).min(), at(ip(f), "mbpo", 5000).min())),
                steps(ip(f).env_steps.max()),
            ],
            holds=lambda f: (
                intervals_overlap(
                    iqm(f, ip(f), f"{IP}/aggregate", "cvae_mbpo", 0.5),
                    iqm(f, ip(f), f"{IP}/aggregate", "mbpo", 0.5),
                )
                and min(at(ip(f), "cvae_mbpo", 5000).min(), at(ip(f), "mbpo", 5000).min())
                == ip(f)["return"].max()
            ),
        ),
        Quote(
            CLAIM_A,
            "2,750 env steps on average (2,000 on its best seed; 3 seeds). Its IQM at 2,500 "
            "steps, 0.87 [0.61, 1.00], lies above CVAE-MBPO's",
            lambda f: [
                steps(np.mean(reached(ip(f), "ampo"))),
                steps(min(reached(ip(f), "ampo"))),
                integer(n_seeds(ip(f), "ampo")),
                iqm_step(ip(f), 0.5),
                *iqm_parts(f, ip(f), f"{IP}/aggregate", "ampo", 0.5),
            ],
            holds=lambda f: (
                (
                    iqm(f, ip(f), f"{IP}/aggregate", "ampo", 0.5)[0]
                    > iqm(f, ip(f), f"{IP}/aggregate", "cvae_mbpo", 0.5)[2]
                )
                and intervals_overlap(
                    iqm(f, ip(f), f"{IP}/aggregate", "ampo", 0.5),
                    iqm(f, ip(f), f"{IP}/aggregate", "cvae_mbpo", 0.5),
                )
            ),
        ),
        Quote(
            CLAIM_A,
            "which run one update per env step (G = 1): SAC reaches 140 on no seed of 5, DDPG on "
            "one of 3 (at 1,750)",
            lambda f: [
                GIVEN,
                integer(threshold("inverted_pendulum")),
                integer(n_seeds(ip(f), "sac")),
                integer(n_seeds(ip(f), "ddpg")),
                steps(min(first_reaching(ip(f), "ddpg", threshold("inverted_pendulum")).values())),
            ],
            why="G = 1: the model-free algorithms' update-to-data ratio (config)",
        ),
        Table(
            CLAIM_A,
            "| algorithm | 5,500 | 6,000 | 6,500 | 7,000 (seed 0) | 7,500 (seed 0) | IQM at 6,500 |",
            _reacher_table,
            "runs' metrics.csv (paper150_reacher, six algorithms), intervals from aggregate/iqm.csv",
        ),
        Quote(
            CLAIM_A,
            "At 6,500 env steps CVAE-MBPO is at −13.7, MBPO −16.9, AMPO −13.2 and the ablation "
            "−13.5, with IQMs of 0.84, 0.72, 0.85 and 0.82 and overlapping intervals. Every "
            "model-based seed but one is at −18.2 or better (MBPO seed 4: −24.9), every "
            "model-free one at −24.5 or worse. All four beat SAC (−26.7) and DDPG (−25.9) on "
            "average",
            lambda f: [
                GIVEN,
                *(
                    mean_at(reacher(f), a, 6500)
                    for a in ("cvae_mbpo", "mbpo", "ampo", "cvae_no_adapt")
                ),
                *(
                    f2(iqm(f, reacher(f), f"{RE}/aggregate", a)[0])
                    for a in ("cvae_mbpo", "mbpo", "ampo", "cvae_no_adapt")
                ),
                f1(_model_based_at(f, 6500).sort_values().iloc[1]),
                f1(at(reacher(f), "mbpo", 6500).loc[4]),
                f1(_model_free_at(f, 6500).max()),
                *(mean_at(reacher(f), a, 6500) for a in MODEL_FREE),
            ],
            why="6,500: the step of the table",
            holds=lambda f: (
                all(
                    intervals_overlap(
                        iqm(f, reacher(f), f"{RE}/aggregate", a),
                        iqm(f, reacher(f), f"{RE}/aggregate", b),
                    )
                    for a in MODEL_BASED
                    for b in MODEL_BASED
                )
                and min(at(reacher(f), a, 6500).mean() for a in MODEL_BASED)
                > max(at(reacher(f), a, 6500).mean() for a in MODEL_FREE)
            ),
        ),
        Quote(
            CLAIM_A,
            "Over seeds 0–3, MBPO's mean at 6,500 env steps is −14.9, against CVAE-MBPO's −13.7 "
            "over the same seeds.",
            lambda f: [
                GIVEN,
                *(
                    f1(at(reacher(f), a, 6500).loc[[0, 1, 2, 3]].mean())
                    for a in ("mbpo", "cvae_mbpo")
                ),
            ],
            why="6,500: the step of the table",
        ),
        Unchecked(
            CLAIM_A,
            "beside one to four other runs, on a machine whose speed varied by about 2.2× from one "
            "time to another",
            "how the runs shared the machine and its speed: the experiment record's account, not "
            "a committed file's number",
        ),
        Table(
            CLAIM_A,
            "| algorithm | IQM |",
            lambda f: _iqm_rows(f, both(f), f"{RE}/aggregate_pendulum_reacher", SIX, (1.0,)),
            "IQM over both tasks from the runs, intervals from aggregate_pendulum_reacher/iqm.csv",
        ),
    ]
