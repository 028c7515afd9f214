"""The numbers of the whole-run benchmark in ``docs/benchmarks.md``.

The tables of the section "Whole runs" are recomputed from the JSON files of
``benchmarks/whole_run_throughput.py``: per cell its seed-env-steps per second per core, its ratio
to today's single-seed process of the same task and algorithm, its milliseconds per env step and
seed (with and without evaluation) and its SAC phase's share of the window (mean over the cell's
processes).
"""

from __future__ import annotations

from torchrl_cvae.analysis.results_numbers import GIVEN, Files, Quote, Scope, Table, f1, f2

__all__ = ["declared", "scopes"]

PAGE = "docs/benchmarks.md"
SECTION = "Whole runs"
GRID = "benchmarks/results/whole_run_throughput.json"
TASKS = {"inverted_pendulum": "InvertedPendulum", "hopper": "Hopper"}


def run_label(name: str) -> str:
    """``today`` -> ``today: 1 seed per process``; ``fp32/S2`` -> ``fp32, S = 2``."""
    if name.endswith("/today"):
        return "today: 1 seed per process"
    precision, s = name.split("/")[-2:]
    return f"{precision}, S = {s[1:]}"


def _policy_percent(cell: dict) -> str:
    """The SAC phase's share of the window, in percent, mean over the cell's processes."""
    shares = [p["phase_share"].get("policy", 0.0) for p in cell["processes"]]
    return f"{100 * sum(shares) / len(shares):.0f}"


def _grid_rows(f: Files) -> dict[str, list[str]]:
    out = {}
    for name, cell in f.json(GRID)["results"].items():
        if name.startswith("mbrl_window/"):
            continue
        key = f"{TASKS[cell['task']]} {cell['algorithm']} / {run_label(name)}"
        out[key] = [
            f2(cell["seed_env_steps_per_s_per_core"]),
            f"{cell['ratio_to_today']:.2f}×",
            f1(cell["ms_per_env_step_and_seed"]),
            f"{_policy_percent(cell)} %",
        ]
    return out


def _window_rows(f: Files) -> dict[str, list[str]]:
    out = {}
    for name, cell in f.json(GRID)["results"].items():
        if name.startswith("mbrl_window/"):
            key = f"{cell['algorithm']} / {run_label(name)}"
            out[key] = [
                f1(cell["ms_per_env_step_and_seed"]),
                f1(cell["ms_per_env_step_and_seed_without_eval"]),
                f"{cell['ratio_to_today']:.2f}×",
            ]
    return out


def _ratio(f: Files, name: str) -> str:
    return f"{f.json(GRID)['results'][name]['ratio_to_today']:.2f}"


def _s1_ratios(f: Files) -> list[float]:
    cells = f.json(GRID)["results"]
    return [c["ratio_to_today"] for n, c in cells.items() if n.endswith("fp32/S1")]


def declared() -> list:
    return [
        Quote(
            PAGE,
            "S = 5 gives 1.19× today's per-core throughput for InvertedPendulum `cvae_mbpo`, "
            "1.28× for `mbpo` and 1.12× for Hopper `cvae_mbpo`.",
            lambda f: [
                GIVEN,
                _ratio(f, "inverted_pendulum/cvae_mbpo/fp32/S5"),
                _ratio(f, "inverted_pendulum/mbpo/fp32/S5"),
                _ratio(f, "hopper/cvae_mbpo/fp32/S5"),
            ],
            why="S = 5: a cell of the benchmark",
        ),
        Quote(
            PAGE,
            "1.06–1.15× of the compiled single-seed updater",
            lambda f: [GIVEN, GIVEN],
            why="the Stacked seeds section's table above, from stacked_sac_throughput_fp32_compile"
            ".json (a benchmark page's numbers outside this section are not checked yet)",
        ),
        Quote(
            PAGE,
            "with S = 1 run the same code** (the loop of one lane); they differ by 0.93× to "
            "1.08× here, which is the machine's noise and the seeds' (`today`'s processes both "
            "ran seed 0, S = 1's seeds 0 and 1).",
            lambda f: [
                GIVEN,
                *(f"{r:.2f}" for r in (min(_s1_ratios(f)), max(_s1_ratios(f)))),
                GIVEN,
            ],
            why="S = 1: a cell of the benchmark",
        ),
        Quote(
            PAGE,
            "**bf16 is 0.07× of fp32 on this CPU** (InvertedPendulum `cvae_mbpo`, S = 1): without "
            "bfloat16 matmul units autocast emulates them, and the SAC phase takes 97 % of the "
            "window. The aims for bf16 with stacked seeds (2.5× today's per-core "
            "throughput, and 0.35× of mbrl-lib's cost per env step) need a CPU with AVX-512 BF16",
            lambda f: [
                _ratio(f, "inverted_pendulum/cvae_mbpo/bf16/S1"),
                GIVEN,
                _policy_percent(f.json(GRID)["results"]["inverted_pendulum/cvae_mbpo/bf16/S1"]),
                GIVEN,
                GIVEN,
                GIVEN,
            ],
            why="S = 1: a cell; 2.5 and 0.35: the aims, inputs; 512: the name AVX-512",
        ),
        Table(
            PAGE,
            "| task, algorithm | run | seed-env-steps/s per core | × today | ms per env step "
            "and seed | SAC share |",
            _grid_rows,
            GRID,
            section=SECTION,
            key_columns=2,
        ),
        Table(
            PAGE,
            "| algorithm | run | ms per env step and seed | without evaluation | × today |",
            _window_rows,
            GRID,
            section=SECTION,
            key_columns=2,
        ),
    ]


def scopes() -> list[Scope]:
    return [Scope(PAGE, sections=(SECTION,))]
