"""The efficiency page and the gate's cost."""

from __future__ import annotations

import math

from torchrl_cvae.analysis.results_numbers import GIVEN, Files, Quote, Table, f1, f2, integer, steps
from torchrl_cvae.analysis.results_numbers.declared.common import BEYOND, value_range


def declared() -> list:
    return [*_efficiency(), *_gate_cost()]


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


def training_range(f: Files) -> list[str]:
    return value_range(v for r in _bench(f) for v in (_round(r), _round(r, True)) if v is not None)


def rollout_range(f: Files) -> list[str]:
    return value_range(_rollout(r, "ensemble_sampled") for r in _bench(f))


def _efficiency() -> list:
    return [
        Quote(
            EFFICIENCY,
            "a whole model round costs 0.23–0.33× of the ensemble's, an ELBO epoch 0.34–0.47× with "
            "both training losses compiled (0.38–0.62× eager), and one-step accuracy is better or "
            "equal. A CVAE rollout step is 0.74–0.91× as fast as the ensemble's drawn member",
            lambda f: [
                *training_range(f),
                *value_range(v for r in _bench(f) if (v := _epoch(r, True)) is not None),
                *value_range(_epoch(r) for r in _bench(f)),
                *rollout_range(f),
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
                *value_range(
                    (
                        sum(rounds["cvae"][f"{p}_epochs"] for p in ("elbo", "distill", "nll"))
                        for r in _bench(f)
                        for rounds in (r["train_round"], r.get("train_round_compiled"))
                        if rounds
                    ),
                    integer,
                ),
                *value_range(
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
