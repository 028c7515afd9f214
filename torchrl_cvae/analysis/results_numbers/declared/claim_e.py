"""Claim (e) (``docs/results/claim-e.md``)."""

from __future__ import annotations

from scipy import stats

from torchrl_cvae.analysis.results_numbers import GIVEN, Files, Quote, Table, f1, f2, integer
from torchrl_cvae.analysis.results_numbers.declared.common import (
    CLAIM_E,
    RE,
    at,
    intervals_overlap,
    iqm,
    iqm_parts,
    mean_at,
    reacher,
)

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


def episodes_within(f: Files, algorithm: str) -> tuple[int, int]:
    per_seed = _within(f)[algorithm].values()
    return sum(h for h, _ in per_seed), sum(n for _, n in per_seed)


def fisher_p(f: Files) -> float:
    (a, n), (b, m) = episodes_within(f, "cvae_mbpo"), episodes_within(f, "mbpo")
    return float(stats.fisher_exact([[a, n - a], [b, m - b]])[1])


def radius_cm(f: Files) -> str:
    (radius,) = {f.json(f"{RE}/figures/{n}.json")["radius"] for n in TRAJECTORIES}
    return integer(radius * 100)


def declared() -> list:
    def verdict(f):
        (a, n), (b, m) = episodes_within(f, "cvae_mbpo"), episodes_within(f, "mbpo")
        return [
            integer(len(_within(f)["cvae_mbpo"])),
            radius_cm(f),
            integer(a),
            integer(n),
            integer(b),
            integer(m),
            f2(fisher_p(f)),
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
                    "{} of {}".format(*episodes_within(f, a)),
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
            holds=lambda f: intervals_overlap(
                iqm(f, reacher(f), f"{RE}/aggregate", "cvae_mbpo"),
                iqm(f, reacher(f), f"{RE}/aggregate", "mbpo"),
            ),
        ),
        Quote(
            CLAIM_E,
            "The episode counts differ by 4 of 75; Fisher's exact test on 20/75 against 16/75 gives "
            "p ≈ 0.57",
            lambda f: [
                integer(episodes_within(f, "cvae_mbpo")[0] - episodes_within(f, "mbpo")[0]),
                integer(episodes_within(f, "cvae_mbpo")[1]),
                *(integer(x) for x in episodes_within(f, "cvae_mbpo")),
                *(integer(x) for x in episodes_within(f, "mbpo")),
                f2(fisher_p(f)),
            ],
        ),
    ]
