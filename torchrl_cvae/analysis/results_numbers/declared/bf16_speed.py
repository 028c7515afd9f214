"""The numbers of ``docs/benchmarks.md``'s section "bfloat16 on a CPU that multiplies it".

Its SAC-update table is recomputed from ``benchmarks/stacked_sac_throughput.py``'s JSON file of
that CPU (seed-updates per second by CPU time, and the ratio to fp32's eager updater), its
whole-run table from ``benchmarks/whole_run_throughput.py``'s (per cell the rate per core, the
ratio to today's process, milliseconds per env step and seed, and the SAC phase's milliseconds
per update), and the bullets from both and from the committed runs' costs.
"""

from __future__ import annotations

from torchrl_cvae.analysis import run_budget
from torchrl_cvae.analysis.results_numbers import GIVEN, Files, Quote, Scope, Table, f1, f2

__all__ = ["declared", "scopes"]

PAGE = "docs/benchmarks.md"
SECTION = "bfloat16 on a CPU that multiplies it"
UPDATES = "benchmarks/results/stacked_sac_throughput_avx512_bf16.json"
RUNS = "benchmarks/results/whole_run_throughput_avx512_bf16.json"
#: The table's rows: its first cell -> the variant of the JSON file (without the precision).
VARIANTS = {
    "SACUpdater, eager": "updater",
    "SACUpdater(compile=True), the pipeline's default": "updater_compile",
    "stacked, S = 5": "stacked_5",
    "stacked, compile=True, S = 5": "stacked_compile_5",
}
TASKS = {"inverted_pendulum": "InvertedPendulum", "hopper": "Hopper"}


def _update_rows(f: Files) -> dict[str, list[str]]:
    results = f.json(UPDATES)["results"]
    return {
        row: [
            f"{f1(results[f'{p}/{v}']['seed_updates_per_s_cpu'])} "
            f"({results[f'{p}/{v}']['ratio_to_fp32_updater_cpu']:.2f}×)"
            for p in ("fp32", "bf16")
        ]
        for row, v in VARIANTS.items()
    }


def _label(name: str) -> str:
    """``.../today`` -> ``today: fp32, 1 seed per process``; ``.../bf16/S5`` -> ``bf16, S = 5``."""
    if name.endswith("/today"):
        return "today: fp32, 1 seed per process"
    precision, s = name.split("/")[-2:]
    return f"{precision}, S = {s[1:]}"


def _run_rows(f: Files) -> dict[str, list[str]]:
    out = {}
    for name, cell in f.json(RUNS)["results"].items():
        out[f"{TASKS[cell['task']]} {cell['algorithm']} / {_label(name)}"] = [
            f2(cell["seed_env_steps_per_s_per_core"]),
            f"{cell['ratio_to_today']:.2f}×",
            f1(cell["ms_per_env_step_and_seed"]),
            f1(cell["policy_ms_per_update"]),
        ]
    return out


def _ratios(f: Files, s: int) -> list[float]:
    return [c["ratio_to_today"] for n, c in f.json(RUNS)["results"].items() if n.endswith(f"/S{s}")]


def _span(values: list[float]) -> list[str]:
    return [f1(min(values)), f1(max(values))]


def _policy_shares(f: Files) -> list[float]:
    shares = []
    for cell in f.json(RUNS)["results"].values():
        per_process = [p["phase_share"].get("policy", 0.0) for p in cell["processes"]]
        if cell["precision"] == "bf16":
            shares.append(100 * sum(per_process) / len(per_process))
    return shares


def _compiled(f: Files, precision: str) -> float:
    return f.json(UPDATES)["results"][f"{precision}/updater_compile"]["seed_updates_per_s_cpu"]


def declared() -> list:
    return [
        Table(
            PAGE,
            "| seed-updates/s (× fp32 eager `SACUpdater`) | fp32 | bf16 autocast |",
            _update_rows,
            UPDATES,
            section=SECTION,
        ),
        Table(
            PAGE,
            "| task, algorithm | run | seed-env-steps/s per core | × today | ms per env step "
            "and seed | SAC ms per update |",
            _run_rows,
            RUNS,
            section=SECTION,
            key_columns=2,
        ),
        Quote(
            PAGE,
            "**The compiled SAC update is 2.2× faster in bf16** than the float32 update the "
            "pipeline runs today (219.0 against 99.0 seed-updates/s). It was 7.5× slower on the "
            "AVX2-only CPU",
            lambda f: [
                f1(_compiled(f, "bf16") / _compiled(f, "fp32")),
                f1(_compiled(f, "bf16")),
                f1(_compiled(f, "fp32")),
                GIVEN,
            ],
            source=UPDATES,
            why="7.5: the Stacked seeds section's figure, from another CPU's file",
        ),
        Quote(
            PAGE,
            "**A whole run is 1.7–1.9× faster in bf16 with one seed a process, and 2.4–2.8× with "
            "five seeds stacked.** That meets the aim of 2.5× today's per-core throughput on "
            "Hopper, and comes near it on InvertedPendulum. The SAC phase is still 80–93 % of "
            "the window.",
            lambda f: [
                *_span(_ratios(f, 1)),
                *_span(_ratios(f, 5)),
                GIVEN,
                *(f"{x:.0f}" for x in (min(_policy_shares(f)), max(_policy_shares(f)))),
            ],
            source=RUNS,
            why="2.5: the aim, an input",
            holds=lambda f: _ratios(f, 5)[-1] >= 2.5 > _ratios(f, 5)[0],  # [IP, Hopper]
        ),
        Quote(
            PAGE,
            "A committed Hopper run cost about 0.74 s per learning step",
            lambda f: [
                f2(run_budget.measured_costs(f.root / "results")["hopper/cvae_mbpo"].learning)
            ],
            source="results/BUDGET.md",
        ),
    ]


def scopes() -> list[Scope]:
    return [Scope(PAGE, sections=(SECTION,))]
