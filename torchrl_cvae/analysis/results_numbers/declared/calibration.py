"""Beyond the paper: the calibration of the uncertainty signals."""

from __future__ import annotations

import pandas as pd

from torchrl_cvae.analysis.results_numbers import (
    GIVEN,
    Files,
    Quote,
    Table,
    f2,
    integer,
    sig,
    steps,
)
from torchrl_cvae.analysis.results_numbers.declared.common import (
    BEYOND,
    CALIBRATION,
    reacher,
    value_range,
)
from torchrl_cvae.analysis.results_numbers.declared.gating import gated_hopper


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


def declared() -> list:
    return [
        _calibration_table("inverted_pendulum", "Calibration, InvertedPendulum"),
        _calibration_table("reacher", "Calibration, Reacher"),
        _calibration_table("hopper", "Calibration, Hopper"),
        *_calibration_quotes(),
        *_more_calibration_quotes(),
    ]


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
                *value_range(cvae_k1(f)),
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
                *value_range(_cvae_best(f, task)[late(f)]),
                f2(_scores(f, task, "spearman")["cvae"].loc[max(late(f))].max()),
                integer(max(late(f))),
                *value_range(_scores(f, task)["ensemble"].loc[late(f)].to_numpy().ravel()),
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
            lambda f: [GIVEN, *value_range(_scores(f, task)[("cvae", "encoder_kl")].loc[2:])],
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
            lambda f: value_range(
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
                *value_range(_dv_gaps(f, task)[_dv_gaps(f, task) > WITHIN]),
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
                *value_range(v for s in ens for v in auroc(f, "reacher", "ensemble", s)),
                *value_range(v for s in ens for v in rho(f, "reacher", "ensemble", s)),
                GIVEN,
                *value_range(auroc(f, "reacher", "cvae", "decoder_variance", slice(5, None))),
                *value_range(auroc(f, "reacher", "ensemble", "gjs", slice(5, None))),
                f2(rho(f, "reacher", "cvae", "decoder_variance").max()),
            ],
            why="k = 5: where the sentence starts",
        ),
        Quote(
            BEYOND,
            "is at chance on InvertedPendulum and Reacher** (AUROC 0.47–0.59 over all k)",
            lambda f: value_range(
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
                *value_range(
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
                *value_range(auroc(f, "hopper", "cvae", "decoder_variance")),
                *value_range(rho(f, "hopper", "cvae", "decoder_variance")),
                *ks(f, "hopper"),
                f2(_score(f, "hopper", "cvae", "decoder_variance", 1, "kept50_error_ratio")),
                f2(_score(f, "hopper", "ensemble", "disagreement", 1, "kept50_error_ratio")),
                *value_range(auroc(f, "hopper", "ensemble", "aleatoric_variance")),
                *value_range(auroc(f, "hopper", "ensemble", "disagreement")),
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
                *value_range(auroc(f, "hopper", "ensemble", "gjs")),
                *value_range(auroc(f, "hopper", "cvae", "latent_gjs")),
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
