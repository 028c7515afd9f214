"""Beyond the paper: gated rollouts against ungated ones."""

from __future__ import annotations

import math

import pandas as pd

from torchrl_cvae.analysis.results_numbers import (
    GIVEN,
    Files,
    Quote,
    Table,
    Unchecked,
    f1,
    integer,
    steps,
)
from torchrl_cvae.analysis.results_numbers.declared.common import (
    BEYOND,
    GATING,
    IP,
    RE,
    at,
    first_reaching,
    mean_at,
    n_seeds,
    random_frames,
    reacher,
    threshold,
    value_range,
    whole_seconds,
)

GATED = {
    "cvae_mbpo (k = 1)": "cvae_mbpo",
    "cvae_mbpo:k10 (ungated, k = 10)": "cvae_mbpo:k10",
    "cvae_mbpo+macura(latent_gjs)": "cvae_mbpo+macura(latent_gjs)",
    "cvae_mbpo+macura(decoder_variance)": "cvae_mbpo+macura(decoder_variance)",
}


def gated_ip(f: Files) -> pd.DataFrame:
    """The gating aggregate's InvertedPendulum runs (seeds 0 and 1)."""
    return f.runs(f"{IP}/runs/cvae_mbpo", f"{GATING}/runs/inverted_pendulum", seeds=(0, 1))


def gated_reacher(f: Files) -> pd.DataFrame:
    """The gating aggregate's Reacher runs (seed 0)."""
    return f.runs(f"{RE}/runs/cvae_mbpo", f"{GATING}/runs/reacher", seeds=(0,))


def gated_hopper(f: Files) -> pd.DataFrame:
    """The gating aggregate's Hopper runs (seed 0)."""
    return f.runs(f"{GATING}/runs/hopper")


_COSTS: dict[int, tuple[pd.DataFrame, pd.DataFrame]] = {}


def _costs(runs: pd.DataFrame) -> pd.DataFrame:
    """:func:`run_tables.run_costs` of ``runs``, by algorithm (once per runs table)."""
    from torchrl_cvae.analysis.run_tables import run_costs

    cached = _COSTS.get(id(runs))
    if cached is None or cached[0] is not runs:
        cached = _COSTS[id(runs)] = (runs, run_costs(runs).set_index("algorithm"))
    return cached[1]


def _kept(runs, algorithm) -> list[str]:
    costs = _costs(runs).loc[algorithm]
    if math.isnan(costs.kept_share_mean):
        length = runs[runs.algorithm == algorithm]["model/rollout_length"].max()
        return ["all", integer(length)]
    return [f"{integer(100 * costs.kept_share_mean)} %", f1(costs.mean_length_mean)]


def _rollout_seconds(runs, algorithm) -> float:
    return float(_costs(runs).loc[algorithm].rollout_seconds_mean)


def _gated_ip_table(f: Files) -> dict[str, list[str]]:
    runs, out = gated_ip(f), {}
    for label, a in GATED.items():
        firsts = first_reaching(runs, a, threshold("inverted_pendulum"))
        per_seed = " / ".join(
            "–" if s not in firsts else "never" if math.isinf(firsts[s]) else steps(firsts[s])
            for s in (0, 1)
        )
        out[label] = [
            *(mean_at(runs, a, s) for s in (1000, 2000, 3000, 4000)),
            per_seed,
            *_kept(runs, a),
            whole_seconds(_rollout_seconds(runs, a)),
        ]
    return out


def _gated_other_table(f: Files) -> dict[str, list[str]]:
    out = {}
    for task, runs, shown in (
        ("Reacher", gated_reacher(f), (5500, 6000, 6500)),
        ("Hopper", gated_hopper(f), (5500, 6000, 6500, 7000)),
    ):
        for label in ("cvae_mbpo (k = 1)", "cvae_mbpo+macura(decoder_variance)"):
            a = GATED[label]
            seconds = _rollout_seconds(runs, a)
            last = _costs(runs).loc[a].env_steps
            if task == "Reacher":
                cost = (
                    f"{f1(seconds) if seconds < 100 else whole_seconds(seconds)} (to {steps(last)})"
                )
            else:
                cost = whole_seconds(seconds)
            out[f"{task} / {label}"] = [
                *(mean_at(runs, a, s) if s in shown else "" for s in (5500, 6000, 6500, 7000)),
                *_kept(runs, a),
                cost,
            ]
    return out


def _rounds(runs, algorithm) -> int:
    return int(runs[runs.algorithm == algorithm]["model/rounds"].max())


def declared() -> list:
    dv, gjs = "cvae_mbpo+macura(decoder_variance)", "cvae_mbpo+macura(latent_gjs)"

    def ratio(f, runs):
        return _rollout_seconds(runs(f), dv) / _rollout_seconds(runs(f), "cvae_mbpo")

    def after_random(f, runs, algorithm):
        r = runs(f)
        r = r[r.algorithm == algorithm]
        return r[r.env_steps > random_frames(f, r)]["return"]

    return [
        Table(
            BEYOND,
            "| method | at 1,000 | at 2,000 | at 3,000 | at 4,000 | env steps to 140, seeds 0 / 1 "
            "| model data kept | mean branch length | seconds in rollouts |",
            _gated_ip_table,
            "the gating runs' metrics.csv (returns, time/rollout, kept share, branch length)",
        ),
        Table(
            BEYOND,
            "| task | method | at 5,500 | at 6,000 | at 6,500 | at 7,000 | model data kept | mean "
            "branch length | seconds in rollouts |",
            _gated_other_table,
            "the gating runs' metrics.csv",
            key_columns=2,
        ),
        Quote(
            BEYOND,
            "On InvertedPendulum the ungated k = 10 control learned as fast as either gated run "
            "(140 at 2,250 steps on both seeds, against 2,500 / 2,000 with `latent_gjs` and 2,750 "
            "with `decoder_variance`).",
            lambda f: [
                GIVEN,
                integer(threshold("inverted_pendulum")),
                *{steps(v) for v in first_reaching(gated_ip(f), "cvae_mbpo:k10", 140).values()},
                *(steps(v) for v in first_reaching(gated_ip(f), gjs, 140).values()),
                *(steps(v) for v in first_reaching(gated_ip(f), dv, 140).values()),
            ],
            why="k = 10: the control's branch length (config)",
        ),
        Quote(
            BEYOND,
            "Reacher at 6,500: −14.2 gated, against −11.6 to −16.6 for the five ungated seeds",
            lambda f: [
                GIVEN,
                mean_at(gated_reacher(f), dv, 6500),
                f1(at(reacher(f), "cvae_mbpo", 6500).max()),
                f1(at(reacher(f), "cvae_mbpo", 6500).min()),
            ],
            why="6,500: the step of the table",
            holds=lambda f: n_seeds(reacher(f), "cvae_mbpo") == 5,
        ),
        Quote(
            BEYOND,
            "Hopper's ungated run moves between 139 and 247 from one evaluation to the next after "
            "its random phase.",
            lambda f: [
                integer(after_random(f, gated_hopper, "cvae_mbpo").min()),
                integer(after_random(f, gated_hopper, "cvae_mbpo").max()),
            ],
        ),
        Quote(
            BEYOND,
            "With ξ = 1 and ζ = 95 it kept 85–92 % of the model data with `decoder_variance` "
            "(mean branch 8.5–9.2 of 10 steps), and 76 % with `latent_gjs`. The threshold is 95 % "
            "of the first step's bar",
            lambda f: [
                GIVEN,
                GIVEN,
                *value_range(
                    (
                        100 * _costs(r(f)).loc[dv].kept_share_mean
                        for r in (gated_ip, gated_reacher, gated_hopper)
                    ),
                    integer,
                ),
                *value_range(
                    (
                        _costs(r(f)).loc[dv].mean_length_mean
                        for r in (gated_ip, gated_reacher, gated_hopper)
                    ),
                    f1,
                ),
                GIVEN,
                integer(100 * _costs(gated_ip(f)).loc[gjs].kept_share_mean),
                GIVEN,
            ],
            why="ξ, ζ, 10 (the longest branch) and 95 %: the gate's settings (config)",
        ),
        Quote(
            BEYOND,
            "416–441 s per run on Reacher and Hopper and 832 s on InvertedPendulum (19 rollout "
            "rounds, against 7 and 9), 13–21× the ungated k = 1 rollouts of the same task.",
            lambda f: [
                *value_range(
                    (_rollout_seconds(r(f), dv) for r in (gated_reacher, gated_hopper)),
                    whole_seconds,
                ),
                whole_seconds(_rollout_seconds(gated_ip(f), dv)),
                integer(_rounds(gated_ip(f), dv)),
                integer(_rounds(gated_reacher(f), dv)),
                integer(_rounds(gated_hopper(f), dv)),
                *value_range(
                    (ratio(f, r) for r in (gated_ip, gated_reacher, gated_hopper)), integer
                ),
                GIVEN,
            ],
            why="k = 1: the paper's branch length",
        ),
        Quote(
            BEYOND,
            "That is mostly the K = 8 latent draws per branch and step. The ungated k = 10 "
            "rollouts took 589 s; the `latent_gjs` runs, which computed all five signals, in one "
            "piece, 1,920 s.",
            lambda f: [
                GIVEN,
                GIVEN,
                whole_seconds(_rollout_seconds(gated_ip(f), "cvae_mbpo:k10")),
                whole_seconds(_rollout_seconds(gated_ip(f), gjs)),
            ],
            why="K = 8 and k = 10: settings (config)",
        ),
        Quote(
            BEYOND,
            "What sped up learning over the paper's k = 1 was the longer branches",
            lambda f: [GIVEN],
            why="k = 1: the paper's branch length",
        ),
        Quote(
            BEYOND,
            "so the rule behaves like a fixed k = 10 with a few branches cut",
            lambda f: [GIVEN],
            why="k = 10: the gated runs' longest branch (config)",
        ),
        Unchecked(
            BEYOND,
            "The ungated k = 1 runs of InvertedPendulum and Reacher ran on a machine about 2.2× "
            "faster than the other runs",
            "the machine's speed: the experiment records' account, not a committed file's number",
        ),
        Quote(
            BEYOND,
            "The ungated Reacher run went on to 7,500 env steps (11 rollout rounds against the "
            "gated run's 7).",
            lambda f: [
                steps(gated_reacher(f)[gated_reacher(f).algorithm == "cvae_mbpo"].env_steps.max()),
                integer(_rounds(gated_reacher(f), "cvae_mbpo")),
                integer(_rounds(gated_reacher(f), dv)),
            ],
        ),
        Unchecked(
            BEYOND,
            "a sweep over ξ (MACURA tunes it per task, from 0.3 on Walker to 30 on Hopper; below 1 "
            "the gate cuts more), more seeds, and Hopper runs long enough to learn to hop "
            "(MACURA's numbers are at 50,000 env steps; these stop at 7,000).",
            "MACURA's settings and budget, from its paper; 1 and 7,000 are this experiment's ξ and "
            "budget",
        ),
    ]
