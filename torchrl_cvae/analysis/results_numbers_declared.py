"""The declared numbers of the results pages (see :mod:`torchrl_cvae.analysis.results_numbers`).

Each entry quotes a page and says how its numbers are recomputed from the committed files. The
values are computed here from the runs and the files the scripts wrote; a page's text is never an
input. A number that is an input of the experiment (a threshold, a hyper-parameter, a step at
which a table is read) is either computed from the files too (the threshold of the aggregate, the
number of seeds) or marked :data:`GIVEN` with the reason.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

from torchrl_cvae.analysis import results_numbers_benchmarks, results_numbers_planning
from torchrl_cvae.analysis.aggregate import DEFAULT_THRESHOLDS, normalized_scores
from torchrl_cvae.analysis.results_numbers import (
    GIVEN,
    Files,
    Quote,
    Scope,
    Table,
    Unchecked,
    f1,
    f2,
    f3,
    integer,
    sig,
    steps,
)
from torchrl_cvae.analysis.results_numbers import (
    ROOT as ROOT_PATH,
)

__all__ = ["DECLARED", "SCOPES"]

CLAIM_A = "docs/results/claim-a.md"
CLAIM_C = "docs/results/claim-c.md"
CLAIM_D = "docs/results/claim-d.md"
CLAIM_E = "docs/results/claim-e.md"
INDEX = "docs/results/index.md"
BEYOND = "docs/beyond-the-paper.md"
README = "README.md"

IP = "results/paper150_inverted_pendulum"
RE = "results/paper150_reacher"
SW = "results/swimmer_adaptation"
GATING = "results/gating"
CALIBRATION = "results/calibration"
#: The six algorithms of the two claim experiments. The Reacher folder also holds the MBPO
#: seed-4 reruns (``mbpo_esfix*``), which no table of the claim pages includes.
SIX = ("cvae_mbpo", "cvae_no_adapt", "mbpo", "ampo", "sac", "ddpg")
MODEL_BASED = ("cvae_mbpo", "cvae_no_adapt", "mbpo", "ampo")
MODEL_FREE = ("sac", "ddpg")


# ---------------------------------------------------------------------------------------------
# Queries of the raw files


def ip(f: Files) -> pd.DataFrame:
    """The InvertedPendulum runs of the six algorithms."""
    return f.runs(*(f"{IP}/runs/{a}" for a in SIX))


def reacher(f: Files) -> pd.DataFrame:
    """The Reacher runs of the six algorithms (not the MBPO reruns)."""
    return f.runs(*(f"{RE}/runs/{a}" for a in SIX))


def swimmer(f: Files) -> pd.DataFrame:
    """The Swimmer runs (``cvae_mbpo``, ``cvae_no_adapt``)."""
    return f.runs(f"{SW}/runs")


def both(f: Files) -> pd.DataFrame:
    """InvertedPendulum and Reacher together (the cross-task IQM)."""
    return pd.concat([ip(f), reacher(f)], ignore_index=True)


def at(runs: pd.DataFrame, algorithm: str, step: int) -> pd.Series:
    """The return of each seed of ``algorithm`` at ``step`` (seeds that reached it)."""
    rows = runs[(runs.algorithm == algorithm) & (runs.env_steps == step)]
    return rows.set_index("seed")["return"].sort_index()


def n_seeds(runs: pd.DataFrame, algorithm: str) -> int:
    """How many seeds ``algorithm`` has."""
    return runs[runs.algorithm == algorithm].seed.nunique()


def mean_range(runs: pd.DataFrame, algorithm: str, step: int, fmt=f1) -> str:
    """``mean (min to max)`` over the seeds at ``step``; empty if no seed reached it."""
    values = at(runs, algorithm, step)
    if values.empty:
        return ""
    return f"{fmt(values.mean())} ({fmt(values.min())} to {fmt(values.max())})"


def mean_at(runs: pd.DataFrame, algorithm: str, step: int, fmt=f1) -> str:
    """The mean over seeds at ``step``; empty if no seed reached it."""
    values = at(runs, algorithm, step)
    return "" if values.empty else fmt(values.mean())


def first_reaching(runs: pd.DataFrame, algorithm: str, threshold: float) -> dict[int, float]:
    """Each seed's first evaluation step with return >= ``threshold`` (``inf``: never)."""
    out = {}
    for seed, run in runs[runs.algorithm == algorithm].groupby("seed"):
        hit = run[run["return"] >= threshold].env_steps
        out[int(seed)] = float(hit.min()) if len(hit) else math.inf
    return out


def threshold(task: str) -> float:
    """The aggregate's threshold for "solved"."""
    return DEFAULT_THRESHOLDS[task]


def iqm(f: Files, runs: pd.DataFrame, aggregate: str, algorithm: str, fraction: float = 1.0):
    """(IQM, low, high): the IQM recomputed from the raw returns (min-max normalised over the
    runs at that step, as :func:`aggregate.normalized_scores`), the bootstrap interval read from
    ``aggregate/iqm.csv``; raises if the file's IQM differs from the recomputed one."""
    scores, at_steps, _ = f.cached(
        ("normalized_scores", id(runs), fraction), lambda: normalized_scores(runs, fraction)
    )
    point = float(stats.trim_mean(scores[algorithm].reshape(-1), 0.25))
    label = " ".join(f"{t}:{s}" for t, s in at_steps.items())
    table = f.csv(f"{aggregate}/iqm.csv")
    row = table[(table.at_steps == label) & (table.algorithm == algorithm)]
    if len(row) != 1:
        raise ValueError(f"{aggregate}/iqm.csv has no row {label} {algorithm}")
    row = row.iloc[0]
    if not math.isclose(row.iqm, point, abs_tol=1e-9):
        raise ValueError(f"{aggregate}/iqm.csv says IQM {row.iqm}, the raw returns {point}")
    return point, float(row.ci_low), float(row.ci_high)


def iqm_text(*args, **kwargs) -> str:
    """``IQM [low, high]`` at two decimals."""
    point, low, high = iqm(*args, **kwargs)
    return f"{f2(point)} [{f2(low)}, {f2(high)}]"


def iqm_parts(*args, **kwargs) -> list[str]:
    """IQM, low, high at two decimals (the numbers of an ``IQM [low, high]`` text)."""
    return [f2(x) for x in iqm(*args, **kwargs)]


def iqm_step(runs: pd.DataFrame, fraction: float) -> str:
    """The env step at which :func:`iqm` reads the runs at ``fraction`` (one task)."""
    (step,) = normalized_scores(runs, fraction)[1].values()
    return steps(step)


# ---------------------------------------------------------------------------------------------
# Claim (a)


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


def _claim_a() -> list:
    def reached(runs, a):
        return [v for v in first_reaching(runs, a, threshold("inverted_pendulum")).values()]

    return [
        Quote(
            CLAIM_A,
            "AMPO reached InvertedPendulum's threshold sooner on its 3 seeds",
            lambda f: [integer(n_seeds(ip(f), "ampo"))],
        ),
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
                _overlap(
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
                and _overlap(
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
                    _overlap(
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


# ---------------------------------------------------------------------------------------------
# Claim (c)


def _prior_kl(f: Files, experiment: str, name: str) -> dict:
    return f.json(f"{experiment}/figures/prior_kl_{name}.json")["algorithms"]


def _tsne(f: Files, experiment: str, name: str) -> dict:
    runs = f.json(f"{experiment}/figures/latent_tsne_{name}_seed0.json")["runs"]
    return {r["algorithm"]: r for r in runs}


def _last_kl(f, experiment, name, algorithm) -> list[float]:
    return sorted(v["kl"] for v in _prior_kl(f, experiment, name)[algorithm]["last"].values())


def _kl_band(f, experiment, name) -> tuple[float, float]:
    kl = _prior_kl(f, experiment, name)
    return min(v["mean_min"] for v in kl.values()), max(v["mean_max"] for v in kl.values())


def _after_first(runs: pd.DataFrame, algorithm: str, level: float) -> dict[int, pd.DataFrame]:
    """Per seed, the evaluations after the first one at or above ``level``."""
    out = {}
    for seed, run in runs[runs.algorithm == algorithm].groupby("seed"):
        run = run.sort_values("env_steps")
        hit = run[run["return"] >= level].env_steps
        if len(hit):
            out[int(seed)] = run[run.env_steps > hit.min()]
    return out


def _lowest_after(runs, algorithm, level, seed) -> pd.Series:
    rest = _after_first(runs, algorithm, level)[seed]
    return rest.loc[rest["return"].idxmin()]


#: "Fell far back": below this share of the maximum return after first reaching it (below it a
#: fall, above it a dip).
FAR_BACK = 0.5


def _fell_far_back(runs, algorithm, level) -> list[int]:
    return [
        s
        for s, rest in _after_first(runs, algorithm, level).items()
        if (rest["return"] < FAR_BACK * level).any()
    ]


def _held(runs, algorithm, level, step) -> int:
    return int((at(runs, algorithm, step) >= level).sum())


def _swimmer_table(f: Files) -> dict[str, list[str]]:
    runs, out = swimmer(f), {}
    for a in ("cvae_mbpo", "cvae_no_adapt"):
        late = runs[(runs.algorithm == a) & (runs.env_steps >= 2250) & (runs.env_steps <= 6500)]
        per_seed = late.groupby("seed")["return"].mean().sort_index()
        out[a] = [
            *(mean_range(runs, a, s) for s in (3000, 4000, 5000, 6000, 6500)),
            " / ".join(f1(v) for v in per_seed),
            iqm_text(f, runs, f"{SW}/aggregate", a, 0.5),
            iqm_text(f, runs, f"{SW}/aggregate", a, 1.0),
        ]
    return out


def _swimmer_seed_means(f, a) -> pd.Series:
    runs = swimmer(f)
    late = runs[(runs.algorithm == a) & (runs.env_steps >= 2250) & (runs.env_steps <= 6500)]
    return late.groupby("seed")["return"].mean()


def _random_frames(f: Files, runs: pd.DataFrame) -> int:
    (value,) = {f.config(d, "task.init_random_frames") for d in runs.run_dir.unique()}
    return int(value)


def _overlap(a: tuple, b: tuple) -> bool:
    return a[1] <= b[2] and b[1] <= a[2]


def _claim_c() -> list:
    def ip_max(f):
        return float(ip(f)["return"].max())

    return [
        Quote(
            CLAIM_C,
            "2,900 against 3,550 env steps on average. The IQM at 2,500 steps is 0.54 [0.20, 0.92] "
            "without adaptation and 0.31 [0.04, 0.66] with it.",
            lambda f: [
                *(
                    steps(
                        np.mean(
                            list(first_reaching(ip(f), a, threshold("inverted_pendulum")).values())
                        )
                    )
                    for a in ("cvae_no_adapt", "cvae_mbpo")
                ),
                iqm_step(ip(f), 0.5),
                *iqm_parts(f, ip(f), f"{IP}/aggregate", "cvae_no_adapt", 0.5),
                *iqm_parts(f, ip(f), f"{IP}/aggregate", "cvae_mbpo", 0.5),
            ],
        ),
        Quote(
            CLAIM_C,
            "reached 140 no later",
            lambda f: [integer(threshold("inverted_pendulum"))],
        ),
        Quote(
            CLAIM_C,
            "With adaptation, all 5 seeds held 150 at the end; without it, 4 of 5 did.",
            lambda f: [
                integer(n_seeds(ip(f), "cvae_mbpo")),
                integer(ip_max(f)),
                integer(_held(ip(f), "cvae_no_adapt", ip_max(f), 5000)),
                integer(n_seeds(ip(f), "cvae_no_adapt")),
            ],
            holds=lambda f: (
                _held(ip(f), "cvae_mbpo", ip_max(f), 5000) == n_seeds(ip(f), "cvae_mbpo")
            ),
        ),
        Quote(
            CLAIM_C,
            "After first reaching 150, two of the five seeds without adaptation fell far back: "
            "seed 0 to 55.6 at 4,250 env steps, seed 2 to 64.0 at 4,500 (it ended at 104.8); "
            "seed 1 dipped to 120.0 once. With adaptation the lowest evaluation after reaching 150 "
            "was 126.4 (seed 2, one evaluation). That hints at stability rather than speed, but 5 "
            "seeds cannot tell the two apart.",
            lambda f: [
                integer(ip_max(f)),
                f1(_lowest_after(ip(f), "cvae_no_adapt", ip_max(f), 0)["return"]),
                steps(_lowest_after(ip(f), "cvae_no_adapt", ip_max(f), 0).env_steps),
                f1(_lowest_after(ip(f), "cvae_no_adapt", ip_max(f), 2)["return"]),
                steps(_lowest_after(ip(f), "cvae_no_adapt", ip_max(f), 2).env_steps),
                f1(at(ip(f), "cvae_no_adapt", 5000).loc[2]),
                f1(_lowest_after(ip(f), "cvae_no_adapt", ip_max(f), 1)["return"]),
                integer(ip_max(f)),
                f1(
                    min(
                        r["return"].min()
                        for r in _after_first(ip(f), "cvae_mbpo", ip_max(f)).values()
                    )
                ),
                integer(n_seeds(ip(f), "cvae_mbpo")),
            ],
            holds=lambda f: (
                _fell_far_back(ip(f), "cvae_no_adapt", ip_max(f)) == [0, 2]
                and n_seeds(ip(f), "cvae_no_adapt") == 5
                and _fell_far_back(ip(f), "cvae_mbpo", ip_max(f)) == []
            ),
        ),
        Quote(
            CLAIM_C,
            "is 0.008 with adaptation and 0.267 without (same bandwidths;",
            lambda f: [
                f3(_tsne(f, IP, "inverted_pendulum")[a]["mmd2_real_vs_model"])
                for a in ("cvae_mbpo", "cvae_no_adapt")
            ],
            source="figures/latent_tsne_inverted_pendulum_seed0.json",
        ),
        Quote(
            CLAIM_C,
            "stays between 0.02 and 0.13 nats on average over seeds for both variants over "
            "training. At 5,000 env steps it is 0.082 with adaptation and 0.105 without (means "
            "over 5 seeds); per seed 0.065–0.096 with adaptation and 0.043–0.208 without, so the "
            "ranges overlap.",
            lambda f: [
                *(f2(x) for x in _kl_band(f, IP, "inverted_pendulum")),
                steps(
                    {
                        v["env_steps"]
                        for a in _prior_kl(f, IP, "inverted_pendulum").values()
                        for v in a["last"].values()
                    }.pop()
                ),
                f3(_prior_kl(f, IP, "inverted_pendulum")["cvae_mbpo"]["last_mean"]),
                f3(_prior_kl(f, IP, "inverted_pendulum")["cvae_no_adapt"]["last_mean"]),
                integer(len(_prior_kl(f, IP, "inverted_pendulum")["cvae_mbpo"]["last"])),
                *(
                    f3(x)
                    for a in ("cvae_mbpo", "cvae_no_adapt")
                    for x in (
                        _last_kl(f, IP, "inverted_pendulum", a)[0],
                        _last_kl(f, IP, "inverted_pendulum", a)[-1],
                    )
                ),
            ],
            source="figures/prior_kl_inverted_pendulum.json",
            holds=lambda f: (
                _last_kl(f, IP, "inverted_pendulum", "cvae_no_adapt")[0]
                <= _last_kl(f, IP, "inverted_pendulum", "cvae_mbpo")[-1]
            ),
        ),
        Table(
            CLAIM_C,
            "| algorithm | 5,500 | 6,000 | 6,500 | IQM at 6,500 |",
            lambda f: {
                a: [
                    *(mean_at(reacher(f), a, s) for s in (5500, 6000, 6500)),
                    iqm_text(f, reacher(f), f"{RE}/aggregate", a),
                ]
                for a in ("cvae_mbpo", "cvae_no_adapt")
            },
        ),
        Table(
            CLAIM_C,
            "| algorithm | 3,000 | 4,000 | 5,000 | 6,000 | 6,500 | mean of the evaluations "
            "2,250–6,500, per seed | IQM at 3,250 | IQM at 6,500 |",
            _swimmer_table,
            "swimmer_adaptation runs' metrics.csv, intervals from aggregate/iqm.csv",
        ),
        Quote(
            CLAIM_C,
            "The per-seed means are over the 18 evaluations from 2,250 to 6,500 env steps",
            lambda f: [
                integer(
                    swimmer(f)[(swimmer(f).env_steps >= 2250) & (swimmer(f).env_steps <= 6500)]
                    .groupby(["algorithm", "seed"])
                    .size()
                    .unique()
                    .item()
                ),
                steps(_random_frames(f, swimmer(f)) + 250),
                steps(swimmer(f).env_steps.max()),
            ],
        ),
        Unchecked(
            CLAIM_C,
            "Both climb from about 6 (the untrained policy) to about 30** within 2,000 learning steps",
            "a rounded description of the curves (the table gives the numbers)",
        ),
        Quote(
            CLAIM_C,
            "A single evaluation of 5 episodes is noisy here: one `cvae_mbpo` seed fell to 11.6 at "
            "6,000 and was back at 30.6 at 6,500.",
            lambda f: [
                integer(f.config(swimmer(f).run_dir.iloc[0], "eval_episodes")),
                f1(at(swimmer(f), "cvae_mbpo", 6000).min()),
                GIVEN,
                f1(
                    at(swimmer(f), "cvae_mbpo", 6500).loc[
                        at(swimmer(f), "cvae_mbpo", 6000).idxmin()
                    ]
                ),
                GIVEN,
            ],
            why="6,000 and 6,500: steps of the table",
        ),
        Quote(
            CLAIM_C,
            "CVAE-MBPO led at 4,000 env steps (31.7 against 22.6) and at 6,500 (32.5 against 29.1), "
            "and trailed at 5,000 and 6,000. Averaged over the evaluations after the random phase, "
            "the seeds score 26.4–29.0 with adaptation and 25.2–29.0 without. The IQM intervals "
            "overlap at both 3,250 and 6,500 steps. Three seeds and 4,500 learning steps cannot "
            "separate the two",
            lambda f: [
                GIVEN,
                mean_at(swimmer(f), "cvae_mbpo", 4000),
                mean_at(swimmer(f), "cvae_no_adapt", 4000),
                GIVEN,
                mean_at(swimmer(f), "cvae_mbpo", 6500),
                mean_at(swimmer(f), "cvae_no_adapt", 6500),
                GIVEN,
                GIVEN,
                f1(_swimmer_seed_means(f, "cvae_mbpo").min()),
                f1(_swimmer_seed_means(f, "cvae_mbpo").max()),
                f1(_swimmer_seed_means(f, "cvae_no_adapt").min()),
                f1(_swimmer_seed_means(f, "cvae_no_adapt").max()),
                iqm_step(swimmer(f), 0.5),
                iqm_step(swimmer(f), 1.0),
                steps(swimmer(f).env_steps.max() - _random_frames(f, swimmer(f))),
            ],
            why="4,000 to 6,500: steps of the table, where the comparison is read",
            holds=lambda f: (
                all(
                    (
                        at(swimmer(f), "cvae_mbpo", s).mean()
                        > at(swimmer(f), "cvae_no_adapt", s).mean()
                    )
                    == led
                    for s, led in ((4000, True), (6500, True), (5000, False), (6000, False))
                )
                and all(
                    _overlap(
                        iqm(f, swimmer(f), f"{SW}/aggregate", "cvae_mbpo", x),
                        iqm(f, swimmer(f), f"{SW}/aggregate", "cvae_no_adapt", x),
                    )
                    for x in (0.5, 1.0)
                )
            ),
        ),
        Quote(
            CLAIM_C,
            "stays between about 2 and 5 nats for both: means over seeds 2.1–5.3 with adaptation "
            "and 2.3–5.0 without over training. At 6,500 env steps it is 4.8 with adaptation and "
            "2.8 without (per seed 2.8–5.9 against 2.2–3.6).",
            lambda f: [
                *(integer(x) for x in _kl_band(f, SW, "swimmer")),
                *(
                    f1(_prior_kl(f, SW, "swimmer")[a][k])
                    for a in ("cvae_mbpo", "cvae_no_adapt")
                    for k in ("mean_min", "mean_max")
                ),
                steps(
                    {
                        v["env_steps"]
                        for a in _prior_kl(f, SW, "swimmer").values()
                        for v in a["last"].values()
                    }.pop()
                ),
                *(
                    f1(_prior_kl(f, SW, "swimmer")[a]["last_mean"])
                    for a in ("cvae_mbpo", "cvae_no_adapt")
                ),
                *(
                    f1(x)
                    for a in ("cvae_mbpo", "cvae_no_adapt")
                    for x in (_last_kl(f, SW, "swimmer", a)[0], _last_kl(f, SW, "swimmer", a)[-1])
                ),
            ],
            source="figures/prior_kl_swimmer.json",
        ),
        Quote(
            CLAIM_C,
            "MMD² 0.025 with adaptation against 1.05 without",
            lambda f: [
                f3(_tsne(f, SW, "swimmer")["cvae_mbpo"]["mmd2_real_vs_model"]),
                f2(_tsne(f, SW, "swimmer")["cvae_no_adapt"]["mmd2_real_vs_model"]),
            ],
            source="figures/latent_tsne_swimmer_seed0.json",
        ),
    ]


# ---------------------------------------------------------------------------------------------
# Claim (d)


def _claim_d() -> list:
    def row(f, experiment, name):
        t = _tsne(f, experiment, name)
        return [
            f2(t["cvae_mbpo"]["knn_r2_latent"]),
            f2(t["cvae_no_adapt"]["knn_r2_latent"]),
            f"{f2(t['cvae_mbpo']['knn_r2_state'])} and {f2(t['cvae_no_adapt']['knn_r2_state'])}",
            "",
        ]

    return [
        Table(
            CLAIM_D,
            "| task, seed 0 | from the latent means, `cvae_mbpo` | from the latent means, "
            "`cvae_no_adapt` | from the states | file |",
            lambda f: {
                "InvertedPendulum, 5,000 env steps (14-d latent, 4-d state)": row(
                    f, IP, "inverted_pendulum"
                ),
                "Swimmer, 6,500 env steps (8-d state)": row(f, SW, "swimmer"),
            },
            "figures/latent_tsne_*_seed0.json (knn_r2_latent, knn_r2_state)",
        ),
    ]


# ---------------------------------------------------------------------------------------------
# Claim (e)

TRAJECTORIES = (
    "reacher_trajectories",
    "reacher_trajectories_seeds12",
    "reacher_trajectories_seeds34",
)
#: The checkpoints every seed kept (seed 0 also kept 7,000 and 7,500).
CHECKPOINTS = (5500, 6000, 6500)


def _within(f: Files) -> dict[str, dict[int, tuple[int, int]]]:
    """Per algorithm and seed: (episodes that came within the radius, episodes), over the
    checkpoints of :data:`CHECKPOINTS`."""
    out: dict[str, dict[int, tuple[int, int]]] = {}
    for name in TRAJECTORIES:
        for run, checkpoints in f.json(f"{RE}/figures/{name}.json")["runs"].items():
            algorithm, seed = run.split("/seed")
            if algorithm not in ("cvae_mbpo", "mbpo"):
                continue
            kept = [c for c in checkpoints if c["env_steps"] in CHECKPOINTS]
            hits = sum(s is not None for c in kept for s in c["steps_to_radius"])
            total = sum(len(c["steps_to_radius"]) for c in kept)
            out.setdefault(algorithm, {})[int(seed)] = (hits, total)
    return out


def _totals(f: Files, algorithm: str) -> tuple[int, int]:
    per_seed = _within(f)[algorithm].values()
    return sum(h for h, _ in per_seed), sum(n for _, n in per_seed)


def _fisher(f: Files) -> float:
    (a, n), (b, m) = _totals(f, "cvae_mbpo"), _totals(f, "mbpo")
    return float(stats.fisher_exact([[a, n - a], [b, m - b]])[1])


def _radius_cm(f: Files) -> str:
    (radius,) = {f.json(f"{RE}/figures/{n}.json")["radius"] for n in TRAJECTORIES}
    return integer(radius * 100)


def _claim_e() -> list:
    def verdict(f):
        (a, n), (b, m) = _totals(f, "cvae_mbpo"), _totals(f, "mbpo")
        return [
            integer(len(_within(f)["cvae_mbpo"])),
            _radius_cm(f),
            integer(a),
            integer(n),
            integer(b),
            integer(m),
            f2(_fisher(f)),
        ]

    def better(f):
        runs = reacher(f)
        diff = at(runs, "cvae_mbpo", 6500) - at(runs, "mbpo", 6500)
        return [integer((diff > 0).sum()), integer(diff.notna().sum())]

    return [
        Quote(
            CLAIM_E,
            "Over 5 seeds CVAE-MBPO's fingertip came within 2 cm of the target in 20 of 75 "
            "evaluation episodes, MBPO's in 16 of 75: a two-sided Fisher exact test gives p ≈ 0.57.",
            verdict,
            source="figures/reacher_trajectories*.json",
        ),
        Table(
            CLAIM_E,
            "| algorithm | seed 0 | seed 1 | seed 2 | seed 3 | seed 4 | all |",
            lambda f: {
                a: [
                    *(f"{h} of {n}" for _, (h, n) in sorted(_within(f)[a].items())),
                    "{} of {}".format(*_totals(f, a)),
                ]
                for a in ("cvae_mbpo", "mbpo")
            },
            "figures/reacher_trajectories*.json, checkpoints 5,500, 6,000, 6,500",
        ),
        Quote(
            CLAIM_E,
            "CVAE-MBPO was ahead on average at 5,500 env steps (−18.6 against −22.5) and at 6,500 "
            "(−13.7 against −16.9, better on 4 seeds of 5), and level at 6,000 (−15.9 against "
            "−16.3)",
            lambda f: [
                GIVEN,
                mean_at(reacher(f), "cvae_mbpo", 5500),
                mean_at(reacher(f), "mbpo", 5500),
                GIVEN,
                mean_at(reacher(f), "cvae_mbpo", 6500),
                mean_at(reacher(f), "mbpo", 6500),
                *better(f),
                GIVEN,
                mean_at(reacher(f), "cvae_mbpo", 6000),
                mean_at(reacher(f), "mbpo", 6000),
            ],
            why="5,500, 6,000, 6,500: the checkpoints of the table",
        ),
        Quote(
            CLAIM_E,
            "The IQMs at 6,500, 0.84 [0.73, 0.90] and 0.72 [0.40, 0.88], overlap, and MBPO's lower "
            "mean comes mostly from one seed (−24.9).",
            lambda f: [
                GIVEN,
                *iqm_parts(f, reacher(f), f"{RE}/aggregate", "cvae_mbpo"),
                *iqm_parts(f, reacher(f), f"{RE}/aggregate", "mbpo"),
                f1(at(reacher(f), "mbpo", 6500).min()),
            ],
            why="6,500: the step of the table",
            holds=lambda f: _overlap(
                iqm(f, reacher(f), f"{RE}/aggregate", "cvae_mbpo"),
                iqm(f, reacher(f), f"{RE}/aggregate", "mbpo"),
            ),
        ),
        Quote(
            CLAIM_E,
            "The episode counts differ by 4 of 75; Fisher's exact test on 20/75 against 16/75 gives "
            "p ≈ 0.57",
            lambda f: [
                integer(_totals(f, "cvae_mbpo")[0] - _totals(f, "mbpo")[0]),
                integer(_totals(f, "cvae_mbpo")[1]),
                *(integer(x) for x in _totals(f, "cvae_mbpo")),
                *(integer(x) for x in _totals(f, "mbpo")),
                f2(_fisher(f)),
            ],
        ),
    ]


# ---------------------------------------------------------------------------------------------
# The verdict tables (docs/results/index.md, README.md)


def _verdicts(f: Files, with_page: bool) -> dict[str, list[object]]:
    (a, n), (b, m) = _totals(f, "cvae_mbpo"), _totals(f, "mbpo")
    rows = {
        "(a)": [f"({integer(n_seeds(ip(f), 'ampo'))} seeds)"],
        "(b)": [""],
        "(c)": [""],
        "(d)": [""],
        "(e)": [f"{a} of {n} {b} of {m} {_radius_cm(f)} cm p {f2(_fisher(f))}"],
        "One": [" ".join([*_training_range(f), *_rollout_range(f)])],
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
        "claims (a) and (e) and the efficiency verdict, as on their pages",
    )


def _claims(f: Files, page: str, header: str) -> list[str]:
    """The first cells of the table of ``page`` under ``header`` (the claims, as written)."""
    from torchrl_cvae.analysis.results_numbers import _key, _regions, _squash

    for region in _regions((f.root / page).read_text()):
        if region.kind == "tables" and region.text == _squash(header):
            return [_key(row[0]) for row in region.rows[1:]]
    return []


# ---------------------------------------------------------------------------------------------
# Beyond the paper: calibration


def _calibration(f: Files, task: str) -> pd.DataFrame:
    return f.csv(f"{CALIBRATION}/calibration_{task}.csv")


def _score(f, task, model, signal, k, column="auroc_worst10") -> float:
    c = _calibration(f, task)
    (value,) = c[(c.model == model) & (c.signal == signal) & (c.k == k)][column]
    return float(value)


def _scores(f, task, column="auroc_worst10") -> pd.DataFrame:
    """k x (model, signal)."""
    return f.cached(
        ("scores", task, column),
        lambda: _calibration(f, task).pivot_table(
            index="k", columns=["model", "signal"], values=column
        ),
    )


def _calibration_table(task: str, section: str) -> Table:
    def rows(f):
        c = _calibration(f, task)
        out = {}
        for (model, signal), _ in c.groupby(["model", "signal"], sort=False):
            label = f"{'CVAE' if model == 'cvae' else 'ensemble'} {signal}"
            if signal == "gjs":
                label += " (MACURA)"
            out[label] = [
                *(f2(_score(f, task, model, signal, k)) for k in (1, 3, 5, 10)),
                *(f2(_score(f, task, model, signal, k, "spearman")) for k in (1, 10)),
            ]
        return out

    return Table(
        BEYOND,
        "| signal | AUROC, k = 1 | k = 3 | k = 5 | k = 10 | Spearman ρ, k = 1 | k = 10 |",
        rows,
        f"{CALIBRATION}/calibration_{task}.csv (auroc_worst10, spearman)",
        section=section,
        bold_max=True,
    )


def _cvae_best(f, task) -> pd.Series:
    return _scores(f, task)["cvae"].max(axis=1)


def _best_model(f, task) -> pd.Series:
    """Per k, the model whose signal has the highest AUROC."""
    scores = _scores(f, task)
    return scores.idxmax(axis=1).map(lambda c: c[0])


def _flip(f, task) -> int:
    """The first k from which a CVAE signal ranks best at every k."""
    best = _best_model(f, task)
    ks = sorted(best.index)
    return next(k for k in ks if all(best[j] == "cvae" for j in ks if j >= k))


#: "Within" (as the calibration prose uses it): an AUROC gap of at most this, at two decimals.
WITHIN = 0.04


def _dv_gaps(f, task) -> pd.Series:
    cvae = _scores(f, task)["cvae"]
    return (cvae.max(axis=1) - cvae["decoder_variance"]).round(2)


def _range(values, fmt=f2) -> list[str]:
    values = list(values)
    return [fmt(min(values)), fmt(max(values))]


def _calibration_quotes() -> list:
    task = "inverted_pendulum"
    cvae_k1 = lambda f: _scores(f, task)["cvae"].loc[1]
    late = lambda f: [k for k in _scores(f, task).index if k >= _flip(f, task)]
    return [
        Quote(
            BEYOND,
            "(AUROC 0.71; keeping its most certain half keeps 0.79× the mean error). No CVAE "
            "signal does better than chance at k = 1 (0.47–0.58).",
            lambda f: [
                f2(_score(f, task, "ensemble", "disagreement", 1)),
                f2(_score(f, task, "ensemble", "disagreement", 1, "kept50_error_ratio")),
                GIVEN,
                *_range(cvae_k1(f)),
            ],
            why="k = 1: the step the sentence is about",
            holds=lambda f: (
                _best_model(f, task)[1] == "ensemble"
                and _scores(f, task)["ensemble"].loc[1].idxmax() == "disagreement"
            ),
        ),
        Quote(
            BEYOND,
            "Further along a rollout the order flips, from k = 5 on.** At k = 3 and 4 the "
            "ensemble's disagreement still ranks the error best (AUROC 0.62 and 0.67). From k = 5 "
            "to 10 a CVAE signal is best at every step: the latent spread or the decoder "
            "variance, AUROC 0.58–0.68, with ρ up to 0.27 at k = 10. The ensemble's signals fall "
            "to 0.35–0.58 there.",
            lambda f: [
                integer(_flip(f, task)),
                GIVEN,
                GIVEN,
                *(f2(_score(f, task, "ensemble", "disagreement", k)) for k in (3, 4)),
                integer(_flip(f, task)),
                integer(max(_scores(f, task).index)),
                *_range(_cvae_best(f, task)[late(f)]),
                f2(_scores(f, task, "spearman")["cvae"].loc[max(late(f))].max()),
                integer(max(late(f))),
                *_range(_scores(f, task)["ensemble"].loc[late(f)].to_numpy().ravel()),
            ],
            why="k = 3 and 4: the steps the sentence reads (that the disagreement is best there "
            "is tested)",
            holds=lambda f: (
                all(
                    _scores(f, task).loc[k].idxmax() == ("ensemble", "disagreement") for k in (3, 4)
                )
                and set(_scores(f, task)["cvae"].loc[late(f)].idxmax(axis=1))
                <= {"latent_spread", "decoder_variance"}
            ),
        ),
        Quote(
            BEYOND,
            "points the wrong way** from k = 2 on (AUROC 0.34–0.40)",
            lambda f: [GIVEN, *_range(_scores(f, task)[("cvae", "encoder_kl")].loc[2:])],
            why="k = 2: where the sentence starts (that it stays below chance is tested)",
            holds=lambda f: (_scores(f, task)[("cvae", "encoder_kl")].loc[2:] < 0.5).all(),
        ),
        Quote(
            BEYOND,
            "At k = 1 the error of its sampled next state is 0.0104 (squared, averaged over the 4 "
            "state dimensions), its predictive mean's only 0.0002. The ensemble's are 0.0003 and "
            "0.00002. On this near-deterministic task the CVAE's samples are 30× noisier than the "
            "ensemble's.",
            lambda f: [
                GIVEN,
                sig(_score(f, task, "cvae", "decoder_variance", 1, "error_mean"), 3),
                GIVEN,
                sig(_score(f, task, "cvae", "decoder_variance", 1, "predictive_mean_error"), 1),
                sig(_score(f, task, "ensemble", "disagreement", 1, "error_mean"), 1),
                sig(_score(f, task, "ensemble", "disagreement", 1, "predictive_mean_error"), 1),
                sig(
                    _score(f, task, "cvae", "decoder_variance", 1, "error_mean")
                    / _score(f, task, "ensemble", "disagreement", 1, "error_mean"),
                    1,
                ),
            ],
            why="k = 1: the step; 4: InvertedPendulum's state dimension",
        ),
        Quote(
            BEYOND,
            "100 % of the true next states lie within 1σ at k = 1, 39–40 % at k = 3 and 10–12 % at "
            "k = 10 (68 % when calibrated)",
            lambda f: _coverage_quote(f, task),
            why="k: the steps; 68 %: a Gaussian's 1σ coverage",
        ),
        Quote(
            BEYOND,
            "`latent_gjs` stays at or near chance on all three (AUROC 0.33–0.59 over all k).",
            lambda f: _range(
                v
                for t in ("inverted_pendulum", "reacher", "hopper")
                for v in _scores(f, t)[("cvae", "latent_gjs")]
            ),
        ),
        Quote(
            BEYOND,
            "On InvertedPendulum it is within 0.04 AUROC of the CVAE's best signal at 7 of the 10 "
            "steps, and 0.05–0.07 behind it at k = 1, 7 and 8.",
            lambda f: [
                GIVEN,
                integer((_dv_gaps(f, task) <= WITHIN).sum()),
                integer(len(_dv_gaps(f, task))),
                *_range(_dv_gaps(f, task)[_dv_gaps(f, task) > WITHIN]),
                *(integer(k) for k in _dv_gaps(f, task)[_dv_gaps(f, task) > WITHIN].index),
            ],
            why="0.04: the tolerance the sentence sets",
        ),
        Quote(
            BEYOND,
            "`decoder_variance` is the CVAE's best signal at every k on Reacher and Hopper.",
            lambda f: [],
            holds=lambda f: all(
                (_scores(f, t)["cvae"].idxmax(axis=1) == "decoder_variance").all()
                for t in ("reacher", "hopper")
            ),
        ),
    ]


def _coverage(f, task, k) -> list[str]:
    values = _calibration(f, task)
    values = values[values.k == k].groupby("model")["coverage_1sigma"].first() * 100
    return sorted({integer(v) for v in values}, key=float)


def _coverage_quote(f, task) -> list:
    out = []
    for k in (1, 3, 10):
        out += _coverage(f, task, k) + [GIVEN]
    return [*out, GIVEN]


# ---------------------------------------------------------------------------------------------
# Beyond the paper: gated rollouts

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
    """:func:`aggregate.run_costs` of ``runs``, by algorithm (once per runs table)."""
    from torchrl_cvae.analysis.aggregate import run_costs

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


def _seconds(x: float) -> str:
    return f"{round(x):,}"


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
            _seconds(_rollout_seconds(runs, a)),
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
                cost = f"{f1(seconds) if seconds < 100 else _seconds(seconds)} (to {steps(last)})"
            else:
                cost = _seconds(seconds)
            out[f"{task} / {label}"] = [
                *(mean_at(runs, a, s) if s in shown else "" for s in (5500, 6000, 6500, 7000)),
                *_kept(runs, a),
                cost,
            ]
    return out


def _rounds(runs, algorithm) -> int:
    return int(runs[runs.algorithm == algorithm]["model/rounds"].max())


def _gating() -> list:
    dv, gjs = "cvae_mbpo+macura(decoder_variance)", "cvae_mbpo+macura(latent_gjs)"

    def ratio(f, runs):
        return _rollout_seconds(runs(f), dv) / _rollout_seconds(runs(f), "cvae_mbpo")

    def after_random(f, runs, algorithm):
        r = runs(f)
        r = r[r.algorithm == algorithm]
        return r[r.env_steps > _random_frames(f, r)]["return"]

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
                *_range(
                    (
                        100 * _costs(r(f)).loc[dv].kept_share_mean
                        for r in (gated_ip, gated_reacher, gated_hopper)
                    ),
                    integer,
                ),
                *_range(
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
                *_range(
                    (_rollout_seconds(r(f), dv) for r in (gated_reacher, gated_hopper)), _seconds
                ),
                _seconds(_rollout_seconds(gated_ip(f), dv)),
                integer(_rounds(gated_ip(f), dv)),
                integer(_rounds(gated_reacher(f), dv)),
                integer(_rounds(gated_hopper(f), dv)),
                *_range((ratio(f, r) for r in (gated_ip, gated_reacher, gated_hopper)), integer),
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
                _seconds(_rollout_seconds(gated_ip(f), "cvae_mbpo:k10")),
                _seconds(_rollout_seconds(gated_ip(f), gjs)),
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


def _more_calibration_quotes() -> list:
    ens = ("disagreement", "gjs")

    def auroc(f, task, model, signal, ks=slice(None)):
        return _scores(f, task)[(model, signal)].loc[ks]

    def rho(f, task, model, signal, ks=slice(None)):
        return _scores(f, task, "spearman")[(model, signal)].loc[ks]

    def first(f, task, model, column, k):
        c = _calibration(f, task)
        return float(c[(c.model == model) & (c.k == k)][column].iloc[0])

    def coverage(f, task, model, k):
        return integer(100 * first(f, task, model, "coverage_1sigma", k))

    def ks(f, task):
        k = _scores(f, task).index
        return [integer(k.min()), integer(k.max())]

    def run_steps(f, runs, algorithm, seed=0):
        r = runs(f)
        return steps(r[(r.algorithm == algorithm) & (r.seed == seed)].env_steps.max())

    return [
        Quote(
            BEYOND,
            "Over k = 1 to 10 the disagreement and MACURA's GJS reach AUROC 0.63–0.74 and Spearman "
            "ρ 0.33–0.50. The CVAE's best signal, its decoder variance, flags the worst errors "
            "nearly as often from k = 5 on (0.63–0.69, against the GJS's 0.67–0.71), but does not "
            "rank the rest (ρ ≤ 0.11).",
            lambda f: [
                *ks(f, "reacher"),
                *_range(v for s in ens for v in auroc(f, "reacher", "ensemble", s)),
                *_range(v for s in ens for v in rho(f, "reacher", "ensemble", s)),
                GIVEN,
                *_range(auroc(f, "reacher", "cvae", "decoder_variance", slice(5, None))),
                *_range(auroc(f, "reacher", "ensemble", "gjs", slice(5, None))),
                f2(rho(f, "reacher", "cvae", "decoder_variance").max()),
            ],
            why="k = 5: where the sentence starts",
        ),
        Quote(
            BEYOND,
            "is at chance on InvertedPendulum and Reacher** (AUROC 0.47–0.59 over all k)",
            lambda f: _range(
                v
                for t in ("inverted_pendulum", "reacher")
                for v in auroc(f, t, "cvae", "latent_gjs")
            ),
        ),
        Quote(
            BEYOND,
            "The harness's CVAE was trained to convergence on all 6,500 transitions; the ensemble "
            "is the run's, after its training rounds and AMPO's feature adaptation. The CVAE's mean "
            "squared error is 120× lower at k = 1 (0.00009 against 0.0102) and 260× at k = 10.",
            lambda f: [
                run_steps(f, reacher, "ampo"),
                sig(
                    first(f, "reacher", "ensemble", "error_mean", 1)
                    / first(f, "reacher", "cvae", "error_mean", 1),
                    2,
                ),
                GIVEN,
                sig(first(f, "reacher", "cvae", "error_mean", 1), 1),
                sig(first(f, "reacher", "ensemble", "error_mean", 1), 3),
                sig(
                    first(f, "reacher", "ensemble", "error_mean", 10)
                    / first(f, "reacher", "cvae", "error_mean", 10),
                    2,
                ),
                GIVEN,
            ],
            why="k = 1 and 10: the steps compared",
        ),
        Quote(
            BEYOND,
            "Coverage of the 1σ interval at k = 1: 90 % (CVAE; too wide) and 59 % (ensemble; too "
            "narrow). At k = 10 both fall to 13–17 %.",
            lambda f: [
                GIVEN,
                coverage(f, "reacher", "cvae", 1),
                coverage(f, "reacher", "ensemble", 1),
                GIVEN,
                *_range(
                    (
                        100 * first(f, "reacher", m, "coverage_1sigma", 10)
                        for m in ("cvae", "ensemble")
                    ),
                    integer,
                ),
            ],
            why="k = 1 and 10: the steps",
        ),
        Quote(
            BEYOND,
            "AUROC 0.89–0.97 and Spearman ρ 0.57–0.69 over k = 1 to 10. Keeping its most certain "
            "half of the one-step samples keeps 0.11× the mean error (the ensemble's disagreement: "
            "0.18×). The ensemble's own aleatoric variance is nearly as good (0.84–0.93); its "
            "disagreement is next (0.72–0.82).",
            lambda f: [
                *_range(auroc(f, "hopper", "cvae", "decoder_variance")),
                *_range(rho(f, "hopper", "cvae", "decoder_variance")),
                *ks(f, "hopper"),
                f2(_score(f, "hopper", "cvae", "decoder_variance", 1, "kept50_error_ratio")),
                f2(_score(f, "hopper", "ensemble", "disagreement", 1, "kept50_error_ratio")),
                *_range(auroc(f, "hopper", "ensemble", "aleatoric_variance")),
                *_range(auroc(f, "hopper", "ensemble", "disagreement")),
            ],
            holds=lambda f: (
                _scores(f, "hopper").idxmax(axis=1) == ("cvae", "decoder_variance")
            ).all(),
        ),
        Quote(
            BEYOND,
            "both were trained on the same 7,000 transitions, the CVAE by the run, the ensemble by "
            "the harness. One step ahead the CVAE's sampled next state has 1.18× the ensemble's "
            "error (0.071 against 0.060), ten steps ahead 1.8× (0.75 against 0.42).",
            lambda f: [
                run_steps(f, gated_hopper, "cvae_mbpo"),
                sig(
                    first(f, "hopper", "cvae", "error_mean", 1)
                    / first(f, "hopper", "ensemble", "error_mean", 1),
                    3,
                ),
                sig(first(f, "hopper", "cvae", "error_mean", 1), 2),
                sig(first(f, "hopper", "ensemble", "error_mean", 1), 2),
                sig(
                    first(f, "hopper", "cvae", "error_mean", 10)
                    / first(f, "hopper", "ensemble", "error_mean", 10),
                    2,
                ),
                sig(first(f, "hopper", "cvae", "error_mean", 10), 2),
                sig(first(f, "hopper", "ensemble", "error_mean", 10), 2),
            ],
        ),
        Quote(
            BEYOND,
            "for the ensemble (0.42–0.57) as for the CVAE's latent draws (0.33–0.51)",
            lambda f: [
                *_range(auroc(f, "hopper", "ensemble", "gjs")),
                *_range(auroc(f, "hopper", "cvae", "latent_gjs")),
            ],
        ),
        Quote(
            BEYOND,
            "Coverage of the 1σ interval at k = 1: 54 % (CVAE) and 72 % (ensemble); at k = 10, 7 % "
            "and 10 %.",
            lambda f: [
                GIVEN,
                coverage(f, "hopper", "cvae", 1),
                coverage(f, "hopper", "ensemble", 1),
                GIVEN,
                coverage(f, "hopper", "cvae", 10),
                coverage(f, "hopper", "ensemble", 10),
            ],
            why="k = 1 and 10: the steps",
        ),
    ]


# ---------------------------------------------------------------------------------------------
# Efficiency

EFFICIENCY = "docs/results/efficiency.md"
#: Runs A, B, C of the efficiency page.
BENCHMARKS = (
    "benchmarks/results/world_model_efficiency_2threads.json",
    "benchmarks/results/world_model_efficiency.json",
    "benchmarks/results/world_model_efficiency_2threads_compiled.json",
)


def _bench(f: Files) -> list[dict]:
    return [f.json(path)["results"] for path in BENCHMARKS]


def _round(r: dict, compiled: bool = False) -> float | None:
    rounds = r.get("train_round_compiled") if compiled else r["train_round"]
    return None if rounds is None else rounds["cvae"]["seconds"] / rounds["ensemble"]["seconds"]


def _epoch(r: dict, compiled: bool = False) -> float | None:
    epochs = r.get("train_epoch_compiled") if compiled else r["train_epoch"]
    if epochs is None:
        return None
    return epochs["cvae_elbo"]["seconds_median"] / epochs["ensemble"]["seconds_median"]


def _rollout(r: dict, against: str) -> float:
    steps_per_s = r["rollout_1_step"]
    return steps_per_s["cvae"]["transitions_per_s"] / steps_per_s[against]["transitions_per_s"]


def _mse(r: dict, key: str) -> float:
    q = r["test_quality"]
    return q["cvae"][key] / q["ensemble"][key]


def _abc(values, fmt=f2) -> str:
    return " / ".join(fmt(v) for v in values)


def _with_compiled(f: Files, ratio) -> str:
    cells = []
    for r in _bench(f):
        compiled = ratio(r, True)
        text = f2(ratio(r))
        cells.append(text if compiled is None else f"{text} ({f2(compiled)} compiled)")
    return " / ".join(cells)


def _training_range(f: Files) -> list[str]:
    return _range(v for r in _bench(f) for v in (_round(r), _round(r, True)) if v is not None)


def _rollout_range(f: Files) -> list[str]:
    return _range(_rollout(r, "ensemble_sampled") for r in _bench(f))


def _efficiency() -> list:
    return [
        Quote(
            EFFICIENCY,
            "a whole model round costs 0.23–0.33× of the ensemble's, an ELBO epoch 0.34–0.47× with "
            "both training losses compiled (0.38–0.62× eager), and one-step accuracy is better or "
            "equal. A CVAE rollout step is 0.74–0.91× as fast as the ensemble's drawn member",
            lambda f: [
                *_training_range(f),
                *_range(v for r in _bench(f) if (v := _epoch(r, True)) is not None),
                *_range(_epoch(r) for r in _bench(f)),
                *_rollout_range(f),
            ],
            source="benchmarks/results/world_model_efficiency*.json",
            holds=lambda f: all(
                _mse(r, k) <= 1.0 for r in _bench(f) for k in ("one_step_mse", "reward_mse")
            ),
        ),
        Table(
            EFFICIENCY,
            "| what | CVAE / ensemble, A / B / C | files |",
            lambda f: {
                "a whole round to early stopping": [_with_compiled(f, _round), ""],
                "one ELBO epoch": [_with_compiled(f, _epoch), ""],
                "one rollout step, against the drawn member": [
                    _abc(_rollout(r, "ensemble_sampled") for r in _bench(f)),
                    "",
                ],
                "one rollout step, against every member (MBPO's code)": [
                    _abc((_rollout(r, "ensemble_all") for r in _bench(f)), f1),
                    "",
                ],
                "test one-step MSE, next state": [
                    _abc(_mse(r, "one_step_mse") for r in _bench(f)),
                    "",
                ],
                "test one-step MSE, reward": [_abc(_mse(r, "reward_mse") for r in _bench(f)), ""],
            },
            "benchmarks/results/world_model_efficiency*.json (A, B, C)",
        ),
        Quote(
            EFFICIENCY,
            "the CVAE stops early (113–124 epochs over its three phases, against the ensemble's "
            "158–189 dearer epochs)",
            lambda f: [
                *_range(
                    (
                        sum(rounds["cvae"][f"{p}_epochs"] for p in ("elbo", "distill", "nll"))
                        for r in _bench(f)
                        for rounds in (r["train_round"], r.get("train_round_compiled"))
                        if rounds
                    ),
                    integer,
                ),
                *_range(
                    (
                        rounds["ensemble"]["nll_epochs"]
                        for r in _bench(f)
                        for rounds in (r["train_round"], r.get("train_round_compiled"))
                        if rounds
                    ),
                    integer,
                ),
            ],
        ),
    ]


GATE_COST = "benchmarks/results/gate_signal_throughput_1thread.json"


def _gate_cost() -> list:
    def alone(f, signal):
        runs = f.json(GATE_COST)["cvae_signal_alone_chunk_4096"]
        return f2(runs[signal]["seconds_median"] / runs["all"]["seconds_median"])

    return [
        Quote(
            BEYOND,
            "At Hopper sizes, in chunks the CVAE's signal is 2.4× and the ensemble's 2.1× faster "
            "than in one piece.",
            lambda f: [
                f1(f.json(GATE_COST)["results"][k]["chunk_4096"]["speedup"])
                for k in ("cvae latent_gjs", "ensemble gjs")
            ],
            source=GATE_COST,
        ),
        Quote(
            BEYOND,
            "`decoder_variance` alone costs 0.43×, `latent_spread` 0.45×, `encoder_kl` 0.59×, "
            "`latent_gjs` 0.67× (its 28 pairwise divergences are the dear part) and "
            "`prior_variance` 0.07× (no decoding).",
            lambda f: [
                *(
                    alone(f, s)
                    for s in ("decoder_variance", "latent_spread", "encoder_kl", "latent_gjs")
                ),
                integer(math.comb(f.json(GATE_COST)["draws"], 2)),
                alone(f, "prior_variance"),
            ],
            source=GATE_COST,
        ),
        Quote(
            BEYOND,
            "1 thread, 100,000 transitions, median of 3,",
            lambda f: [
                integer(f.json(GATE_COST)["machine"]["torch_threads"]),
                steps(f.json(GATE_COST)["states"]),
                GIVEN,
            ],
            source=GATE_COST,
            why="3: the benchmark's repeats (its code, not its JSON)",
        ),
    ]


# ---------------------------------------------------------------------------------------------
# The algorithm pages' results


ALGORITHMS = "docs/algorithms"
TASKS = (("InvertedPendulum", ip), ("Reacher", reacher), ("Swimmer", swimmer))


def _end(runs: pd.DataFrame, algorithm: str) -> int:
    """The last env step that every seed of ``algorithm`` reached."""
    return int(runs[runs.algorithm == algorithm].groupby("seed").env_steps.max().min())


def _end_return(runs, algorithm, task) -> str:
    """The final return as the algorithm pages write it (and, on InvertedPendulum, the steps to
    its threshold)."""
    step = 5000 if task == "InvertedPendulum" else _end(runs, algorithm)
    values = at(runs, algorithm, step)
    if values.min() == values.max():
        text = f"{f1(values.max())} on every seed"
    else:
        text = f"{f1(values.mean())} ({f1(values.min())} to {f1(values.max())})"
    if task != "InvertedPendulum":
        return text
    bar = integer(threshold("inverted_pendulum"))
    firsts = list(first_reaching(runs, algorithm, threshold("inverted_pendulum")).values())
    reached = [v for v in firsts if math.isfinite(v)]
    if len(reached) == len(firsts):
        return f"{text}; {bar} reached after {steps(np.mean(reached))} env steps on average"
    if not reached:
        return f"{text}; {bar} reached on no seed"
    at_steps = ", ".join(steps(v) for v in reached)
    return f"{text}; {bar} reached on {len(reached)} seed of {len(firsts)} (at {at_steps})"


def _algorithm_table(algorithm: str) -> Table:
    def rows(f):
        out = {}
        for task, runs in TASKS:
            r = runs(f)
            if algorithm not in set(r.algorithm):
                continue
            step = 5000 if task == "InvertedPendulum" else _end(r, algorithm)
            out[task] = [
                steps(step),
                _end_return(r, algorithm, task),
                integer(n_seeds(r, algorithm)),
                "",
            ]
        return out

    return Table(
        f"{ALGORITHMS}/{algorithm}.md",
        "| task | env steps | evaluation return | seeds | page |",
        rows,
        "the claim experiments' runs (metrics.csv)",
    )


def _glance(f: Files) -> dict[str, list[str]]:
    out = {}
    for a in SIX:
        cells = []
        for task, runs in TASKS:
            r = runs(f)
            if a not in set(r.algorithm):
                cells.append("not run")
                continue
            step = 5000 if task == "InvertedPendulum" else _end(r, a)
            values, n = at(r, a, step), n_seeds(r, a)
            if values.min() == values.max():
                cells.append(f"{f1(values.mean())} ({n} seeds)")
            else:
                lo, hi = f1(values.min()), f1(values.max())
                cells.append(f"{f1(values.mean())} ({lo} to {hi}; {n} seeds)")
        out[a] = cells
    return out


def _wall_times(runs: pd.DataFrame, algorithms) -> list[float]:
    r = runs[runs.algorithm.isin(algorithms)]
    return list(r.groupby(["algorithm", "seed"]).wall_time.max())


def _algorithm_pages() -> list:
    model_based = ("cvae_mbpo", "cvae_no_adapt", "mbpo")
    return [
        *(_algorithm_table(a) for a in SIX),
        Table(
            f"{ALGORITHMS}/index.md",
            "| algorithm | InvertedPendulum | Reacher | Swimmer |",
            _glance,
            "the claim experiments' runs (metrics.csv)",
        ),
        Quote(
            f"{ALGORITHMS}/ampo.md",
            "AMPO's runs cost the most wall time: 2,391–3,464 s per InvertedPendulum run, against "
            "705–1,150 s for the other model-based methods",
            lambda f: [
                *_range(_wall_times(ip(f), ("ampo",)), _seconds),
                *_range(_wall_times(ip(f), model_based), _seconds),
            ],
            source="wall_time of the InvertedPendulum runs' metrics.csv",
        ),
        Quote(
            INDEX,
            "A model-based InvertedPendulum run took 705–1,150 s (`wall_time`; AMPO 2,391–3,464 s, "
            "with more runs sharing the cores), SAC and DDPG 86–228 s.",
            lambda f: [
                *_range(_wall_times(ip(f), model_based), _seconds),
                *_range(_wall_times(ip(f), ("ampo",)), _seconds),
                *_range(_wall_times(ip(f), MODEL_FREE), _seconds),
            ],
            source="wall_time of the InvertedPendulum runs' metrics.csv",
        ),
    ]


# ---------------------------------------------------------------------------------------------
# The experiment records' run tables (results/<experiment>/README.md)

#: The experiments whose run table is checked; ``paper150_hopper`` is still running (its table
#: follows the runs as they go); ``planning_mpc``'s tables are declared in
#: :mod:`.results_numbers_planning`.
RECORDS = (IP, RE, SW, GATING)


def _run_rows(
    f: Files, experiment: str, wall: bool, folder: str = "runs"
) -> dict[str, list[str]]:
    """Per run folder under ``folder`` (``ampo/seed0``, ``hopper/cvae_mbpo/seed0``): its env
    steps (the last evaluation of its ``metrics.csv``; a run stopped between checkpoints has a
    ``status.json`` of its last checkpoint), and with ``wall`` its wall time (the last
    ``wall_time`` of its ``metrics.csv``) and the time of its last status update (UTC)."""
    import datetime

    out = {}
    runs = f.root / experiment / folder
    for status in sorted(runs.glob("**/status.json")):
        run = status.parent.relative_to(runs).as_posix()
        record = f.json(status.relative_to(f.root).as_posix())
        metrics = f.csv((status.parent / "metrics.csv").relative_to(f.root).as_posix())
        cells = [str(int(metrics.env_steps.max())), GIVEN]
        if wall:
            updated = datetime.datetime.fromtimestamp(record["updated"], datetime.timezone.utc)
            cells += [_seconds(metrics.wall_time.max()), updated.strftime("%Y-%m-%d %H:%M")]
        out[run] = [*cells, ""]
    return out


def _records() -> list:
    return [
        Table(
            f"{experiment}/README.md",
            header,
            lambda f, e=experiment, w=wall: _run_rows(f, e, w),
            "each run's status.json and metrics.csv",
            why="the state is a word of status.json; its number-free text is not compared",
        )
        for experiment in RECORDS
        for header, wall in (
            ("| run | env steps | state | wall time (s) | last status update (UTC) | code |", True),
            ("| run | env steps | state | code |", False),
        )
        if header in (ROOT_PATH / experiment / "README.md").read_text()
    ] + [
        Table(
            f"{RE}/README.md",
            "| rerun (`runs_mbpo_seed4/`) | env steps | state | code |",
            lambda f: _run_rows(f, RE, False, folder="runs_mbpo_seed4"),
            "each rerun's metrics.csv",
            why="MBPO seed 4's diagnosis reruns, kept apart from runs/; the state is a word",
        )
    ]


# ---------------------------------------------------------------------------------------------
# DECLARED and SCOPES

DECLARED: list = [
    *_claim_a(),
    *_claim_c(),
    *_claim_d(),
    *_claim_e(),
    _calibration_table("inverted_pendulum", "Calibration, InvertedPendulum"),
    _calibration_table("reacher", "Calibration, Reacher"),
    _calibration_table("hopper", "Calibration, Hopper"),
    *_calibration_quotes(),
    *_more_calibration_quotes(),
    *_efficiency(),
    *_gate_cost(),
    *_gating(),
    *_algorithm_pages(),
    *_records(),
    _verdict_table(INDEX, "| claim of the paper | verdict here | page |", True),
    _verdict_table(README, "| claim of the paper | verdict here |", False),
    *results_numbers_planning.declared(),
    *results_numbers_benchmarks.declared(),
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
    *results_numbers_planning.scopes(),
    *results_numbers_benchmarks.scopes(),
]
