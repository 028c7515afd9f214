"""Claim (c): adaptation keeps what was learnt (``docs/results/claim-c.md``)."""

from __future__ import annotations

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
    f3,
    integer,
    steps,
)
from torchrl_cvae.analysis.results_numbers.declared.common import (
    CLAIM_C,
    IP,
    RE,
    SW,
    at,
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
    random_frames,
    reacher,
    swimmer,
    threshold,
)


def _prior_kl(f: Files, experiment: str, name: str) -> dict:
    return f.json(f"{experiment}/figures/prior_kl_{name}.json")["algorithms"]


def tsne_report(f: Files, experiment: str, name: str) -> dict:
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


def declared() -> list:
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
                f3(tsne_report(f, IP, "inverted_pendulum")[a]["mmd2_real_vs_model"])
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
                steps(random_frames(f, swimmer(f)) + 250),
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
                steps(swimmer(f).env_steps.max() - random_frames(f, swimmer(f))),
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
                    intervals_overlap(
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
                f3(tsne_report(f, SW, "swimmer")["cvae_mbpo"]["mmd2_real_vs_model"]),
                f2(tsne_report(f, SW, "swimmer")["cvae_no_adapt"]["mmd2_real_vs_model"]),
            ],
            source="figures/latent_tsne_swimmer_seed0.json",
        ),
    ]
