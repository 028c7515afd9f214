"""A sweep's results: returns at fixed env steps, env steps to a threshold, IQM, learning curves.

    python -m torchrl_cvae.analysis.aggregate results/paper150 --out results/paper150/aggregate
    python -m torchrl_cvae.analysis.aggregate runs/ --steps 2500 5000 --threshold reacher=-20 \
        --seeds 0 1 2

Reads every run folder under the given paths (``config.yaml`` for task, algorithm, gate and seed;
``metrics.csv`` for the evaluation returns) and writes into ``--out``:

* ``returns_at_steps.csv``: per task, algorithm and env step of ``--steps`` (default: every
  evaluation step that all runs of the pair reached): mean, std (ddof 1), min, max of the
  evaluation return over seeds, and the number of seeds.
* ``steps_to_threshold.csv``: per task with a threshold (default: InvertedPendulum 140, near its
  150-step maximum), the first evaluation step at which each seed's return reached it; seeds that
  never did are counted (``reached`` = k/n; ``never<=N``: not by its last evaluation, N) and make
  the median ``inf`` when they are half or more.
* ``iqm.csv``: per algorithm, the interquartile mean over tasks x seeds of the return at the last
  step all runs reached (or at fractions of it: ``--iqm-at 0.5 1.0``), each task's returns
  min-max normalised over all its runs at that step,
  with rliable's stratified-bootstrap 95% interval. Each algorithm enters with the seeds it
  has on every task (rliable needs a runs x tasks matrix per algorithm).
* ``costs.csv``: per task and algorithm, up to the last step all its seeds reached: wall time
  (mean, min, max over seeds), seconds in model rollouts, and a rollout gate's kept share and
  mean branch length (:func:`~torchrl_cvae.analysis.run_tables.run_costs`).
* ``provenance.csv``: per run, how many times it was started or resumed, the commits it ran on
  (``+dirty`` where the code differed), the CPU instruction sets it ran on, and the torch and
  torchrl versions of its last start, from its ``provenance.jsonl`` ("not recorded" for runs
  older than that file; :func:`~torchrl_cvae.analysis.run_tables.run_provenance`).
* ``curves_<task>.png``, ``.pdf`` and ``.csv``: the paper's panel (mean return against env steps
  with the min-max band over seeds, one line per algorithm, SAC's final return, mean over seeds,
  dashed) beside the IQM over seeds with its 95 % bootstrap interval
  (:func:`~torchrl_cvae.analysis.curve_figures.plot_curves`).
* ``curves_tasks.png``, ``.pdf`` and ``.csv``, where the runs span several tasks: the same two
  panels, a column per task, in one figure, as the paper's Fig. 9
  (:func:`~torchrl_cvae.analysis.curve_figures.plot_task_grid`).
* ``summary.md``: the tables and the command.
"""

from __future__ import annotations

import argparse
import contextlib
import glob
import math
import os
import sys
from collections.abc import Iterator

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from torchrl_cvae.analysis.curve_figures import plot_curves, plot_final_returns, plot_task_grid
from torchrl_cvae.analysis.figure_files import command_of
from torchrl_cvae.analysis.run_tables import COST_COLUMNS, run_costs, run_provenance

#: Returns that count as solved, by task (150-step episodes: InvertedPendulum's maximum is 150).
DEFAULT_THRESHOLDS = {"inverted_pendulum": 140.0}
RETURN = "eval/return_mean"


#: What ``gate.signal: null`` meant in the config of a run made before the signal was written
#: into it (2026-12-18): the CVAE's default was then ``latent_gjs``. Newer configs name it.
LEGACY_GATE_SIGNALS = {"cvae": "latent_gjs", "ensemble": "gjs"}


def run_label(cfg, variant: str | None = None) -> str:
    """The method a run's config names: its algorithm, its rollout gate and the gate's signal when
    it has one (``cvae_mbpo+macura(decoder_variance)``), and its ``variant`` when it names one
    (``cvae_mbpo:k10``), so that gated, ungated and changed runs of one algorithm stay apart.
    ``variant`` stands in for a config that names none (runs told apart by where they are)."""
    label, gate = cfg.algorithm.name, cfg.get("gate")
    variant = cfg.get("variant") or variant
    if gate is not None:
        signal = gate.get("signal") or LEGACY_GATE_SIGNALS[cfg.model.name]
        label = f"{label}+{gate.name}({signal})"
    return label if variant is None else f"{label}:{variant}"


def load_runs(
    paths: list[str],
    seeds: list[int] | None = None,
    columns: tuple[str, ...] = (),
    variants: dict[str, str] | None = None,
) -> pd.DataFrame:
    """One row per evaluation of every run under ``paths``: task, algorithm, seed, env_steps,
    return, run_dir, and the CSV's ``columns`` (NaN where a run has none). A folder counts as a
    run if it has ``config.yaml`` and ``metrics.csv``. ``variants`` maps a path to the variant
    that its runs' labels take when their configs name none (:func:`run_label`)."""
    variants = variants or {}
    unknown = set(variants) - set(paths)
    if unknown:
        raise SystemExit(f"--label names paths that are not aggregated: {sorted(unknown)}")
    frames = []
    for path in paths:
        for config in sorted(glob.glob(os.path.join(path, "**", "config.yaml"), recursive=True)):
            run_dir = os.path.dirname(config)
            metrics = os.path.join(run_dir, "metrics.csv")
            if not os.path.isfile(metrics):
                continue
            cfg = OmegaConf.load(config)
            if seeds is not None and cfg.seed not in seeds:
                continue
            rows = pd.read_csv(metrics)
            rows = rows.reindex(columns=["env_steps", RETURN, *columns])
            rows = rows.rename(columns={RETURN: "return"})
            frames.append(
                rows.assign(
                    task=cfg.task.name,
                    algorithm=run_label(cfg, variants.get(path)),
                    seed=cfg.seed,
                    run_dir=run_dir,
                )
            )
    if not frames:
        raise SystemExit(f"no run folders (config.yaml + metrics.csv) under {paths}")
    runs = pd.concat(frames, ignore_index=True)
    duplicated = runs.duplicated(["task", "algorithm", "seed", "env_steps"])
    if duplicated.any():
        twice = runs[duplicated].iloc[0]
        raise SystemExit(
            f"{twice.task}/{twice.algorithm} seed {twice.seed} appears in more than one run "
            "folder; aggregate one of them (pass its folder, or --seeds)."
        )
    return runs[["task", "algorithm", "seed", "env_steps", "return", *columns, "run_dir"]]


def common_steps(runs: pd.DataFrame) -> list[int]:
    """Evaluation steps that every run of the pair reached, per pair; their union, sorted."""
    steps: set[int] = set()
    for _, pair in runs.groupby(["task", "algorithm"]):
        per_seed = [set(g.env_steps) for _, g in pair.groupby("seed")]
        steps |= set.intersection(*per_seed)
    return sorted(steps)


def steps_all_reached(runs: pd.DataFrame) -> set[int]:
    """The evaluation steps that every run in ``runs`` reached."""
    common = set.intersection(*(set(g.env_steps) for _, g in runs.groupby(["algorithm", "seed"])))
    if not common:
        raise ValueError("the runs share no evaluation step")
    return common


def returns_at(runs: pd.DataFrame, steps: list[int]) -> pd.DataFrame:
    """Mean, std, min, max and number of seeds of the return at each of ``steps``."""
    at = runs[runs.env_steps.isin(steps)]
    table = at.groupby(["task", "algorithm", "env_steps"])["return"].agg(
        ["mean", "std", "min", "max", "count"]
    )
    return table.rename(columns={"count": "seeds"}).reset_index()


def steps_to_threshold(runs: pd.DataFrame, thresholds: dict[str, float]) -> pd.DataFrame:
    """Per (task, algorithm): each seed's first evaluation step with return >= the task's threshold
    (``inf`` if never), how many seeds reached it, and the median over all seeds."""
    out = []
    for (task, algorithm), pair in runs.groupby(["task", "algorithm"]):
        if task not in thresholds:
            continue
        firsts, ends = {}, {}
        for seed, run in pair.groupby("seed"):
            hit = run[run["return"] >= thresholds[task]].env_steps
            firsts[int(seed)] = float(hit.min()) if len(hit) else math.inf
            ends[int(seed)] = int(run.env_steps.max())  # "never" means: not by this step
        values = list(firsts.values())
        reached = [v for v in values if math.isfinite(v)]
        out.append(
            dict(
                task=task,
                algorithm=algorithm,
                threshold=thresholds[task],
                reached=f"{len(reached)}/{len(values)}",
                median_steps=float(np.median(values)),  # inf when half or more never reached it
                mean_steps_of_reached=float(np.mean(reached)) if reached else math.inf,
                per_seed=" ".join(
                    f"{s}:{f'never<={ends[s]}' if math.isinf(v) else int(v)}"
                    for s, v in sorted(firsts.items())
                ),
            )
        )
    return pd.DataFrame(out)


def normalized_scores(
    runs: pd.DataFrame, fraction: float = 1.0
) -> tuple[dict[str, np.ndarray], dict[str, int], dict[str, int]]:
    """{algorithm: [seeds x tasks]} of min-max normalised returns at the last common evaluation
    step of each task not beyond ``fraction`` of its last common step (1.0: the end), over the
    tasks every algorithm ran, each algorithm with the seeds it has on all of them (rliable takes
    a different number of runs per algorithm); the step used per task; the seeds per algorithm."""
    algorithms = sorted(runs.algorithm.unique())
    tasks = sorted(t for t, g in runs.groupby("task") if set(g.algorithm) == set(algorithms))
    ran = {(t, a): set(g.seed) for (t, a), g in runs.groupby(["task", "algorithm"])}
    seeds = {
        a: sorted(set.intersection(*(ran[t, a] for t in tasks))) if tasks else []
        for a in algorithms
    }
    if not tasks or not all(seeds.values()):
        raise ValueError(
            "IQM needs at least one task that every algorithm ran, with a seed common to all its "
            "tasks"
        )
    scores = {a: np.zeros((len(seeds[a]), len(tasks))) for a in algorithms}
    steps = {}
    for j, task in enumerate(tasks):
        of_task = pd.concat(
            runs[(runs.task == task) & (runs.algorithm == a) & runs.seed.isin(seeds[a])]
            for a in algorithms
        )
        common = steps_all_reached(of_task)
        step = steps[task] = max(s for s in common if s <= fraction * max(common))
        final = of_task[of_task.env_steps == step].set_index(["algorithm", "seed"])["return"]
        lo, hi = final.min(), final.max()
        for a in algorithms:
            values = np.array([final[(a, s)] for s in seeds[a]], dtype=float)
            scores[a][:, j] = (values - lo) / (hi - lo) if hi > lo else np.zeros(len(seeds[a]))
    return scores, steps, {a: len(seeds[a]) for a in algorithms}


@contextlib.contextmanager
def seeded_numpy(seed: int) -> Iterator[None]:
    """NumPy's global generator seeded with ``seed`` in the block, and put back after it:
    rliable's stratified bootstrap draws from it whatever ``random_state`` says, so a table is
    the same each time only with both seeded."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def iqm_table(
    runs: pd.DataFrame, fractions: tuple[float, ...] = (1.0,), reps: int = 20_000, seed: int = 0
) -> pd.DataFrame:
    """IQM of the normalised returns at each fraction of the runs' length, with rliable's
    stratified-bootstrap 95% interval. ``tied`` names the tasks at whose step every run had the
    same return: min-max normalisation has no range there and scores each run 0, so an IQM of 0
    on such a task means a tie, not the lowest return."""
    from rliable import library as rly
    from rliable import metrics

    rows = []
    for fraction in fractions:
        scores, steps, n_seeds = normalized_scores(runs, fraction)
        # With any spread some run scores 1, so a task whose scores are all 0 is a tie.
        tied = [t for j, t in enumerate(steps) if not any(x[:, j].any() for x in scores.values())]
        with seeded_numpy(seed):
            point, interval = rly.get_interval_estimates(
                scores,
                lambda x: np.array([metrics.aggregate_iqm(x)]),
                reps=reps,
                random_state=np.random.RandomState(seed),
            )
        rows += [
            dict(
                at_steps=" ".join(f"{t}:{s}" for t, s in steps.items()),
                algorithm=a,
                iqm=float(point[a][0]),
                ci_low=float(interval[a][0, 0]),
                ci_high=float(interval[a][1, 0]),
                seeds=n_seeds[a],
                tied=" ".join(tied),
            )
            for a in scores
        ]
    return pd.DataFrame(rows)


def markdown(table: pd.DataFrame) -> str:
    """A pipe table (4 significant digits), without pandas' optional tabulate dependency."""

    def cell(value) -> str:
        return f"{value:.4g}" if isinstance(value, float) else str(value)

    lines = ["| " + " | ".join(table.columns) + " |", "|" + "---|" * len(table.columns)]
    lines += [
        "| " + " | ".join(cell(v) for v in row) + " |" for row in table.itertuples(index=False)
    ]
    return "\n".join(lines)


#: What summary.md says for a table with no rows.
EMPTY = {"steps_to_threshold": "(no task of these runs has a threshold: --threshold task=return)"}


def _task_values(flag: str, items: list[str], convert, example: str) -> dict:
    """``TASK=VALUE`` items of a repeatable option, each value through ``convert``."""
    values = {}
    for item in items:
        task, sep, text = item.partition("=")
        try:
            value = convert(text)
        except ValueError:
            value = None
        if not sep or not task or value is None:
            raise SystemExit(f"{flag} {item!r}: write task=value, e.g. {example}")
        values[task] = value
    return values


def _parse_thresholds(items: list[str]) -> dict[str, float]:
    return {**DEFAULT_THRESHOLDS, **_task_values("--threshold", items, float, "reacher=-20")}


def _parse_curves_from(items: list[str]) -> int | dict[str, int]:
    """``--curves-from``: one ``STEP`` for every task, or ``TASK=STEP`` items."""
    if len(items) == 1 and "=" not in items[0]:
        if not items[0].isdigit():
            raise SystemExit(f"--curves-from {items[0]!r}: write an env step, e.g. 5250")
        return int(items[0])
    return _task_values("--curves-from", items, int, "reacher=5250")


def _parse_label(text: str) -> tuple[str, str]:
    path, sep, variant = text.rpartition("=")
    if not sep or not path or not variant:
        raise SystemExit(f"--label takes PATH=VARIANT, got {text!r}")
    return path, variant


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="+", help="folders holding run folders")
    parser.add_argument(
        "--out", default=None, help="output folder (default: <first path>/aggregate)"
    )
    parser.add_argument("--steps", type=int, nargs="*", default=None, help="env steps of the table")
    parser.add_argument("--threshold", action="append", default=[], help="task=return, repeatable")
    parser.add_argument("--seeds", type=int, nargs="*", default=None, help="only these seeds")
    parser.add_argument("--reps", type=int, default=20_000, help="bootstrap replications")
    parser.add_argument(
        "--iqm-at", type=float, nargs="*", default=[1.0], help="fractions of the runs' length"
    )
    parser.add_argument(
        "--curves-from",
        action="append",
        default=[],
        metavar="[TASK=]STEP",
        help="first env step the learning curves show: STEP for every task, or TASK=STEP, "
        "repeatable (tasks not named start at 0)",
    )
    parser.add_argument(
        "--label",
        action="append",
        default=[],
        metavar="PATH=VARIANT",
        help="label the runs under PATH (one of the paths) <algorithm>:VARIANT where their "
        "configs name no variant (the same algorithm from two experiments), repeatable",
    )
    args = parser.parse_args(argv)
    variants = dict(_parse_label(text) for text in args.label)
    out = args.out or os.path.join(args.paths[0], "aggregate")
    os.makedirs(out, exist_ok=True)
    runs = load_runs(
        args.paths, args.seeds, columns=tuple(COST_COLUMNS.values()), variants=variants
    )
    tables = {
        "returns_at_steps": returns_at(runs, args.steps or common_steps(runs)),
        "steps_to_threshold": steps_to_threshold(runs, _parse_thresholds(args.threshold)),
        "costs": run_costs(runs),
        "provenance": run_provenance(runs),
    }
    try:
        tables["iqm"] = iqm_table(runs, tuple(args.iqm_at), reps=args.reps)
    except ValueError as err:
        print(f"no IQM: {err}", file=sys.stderr)
    for name, table in tables.items():
        table.to_csv(os.path.join(out, f"{name}.csv"), index=False)
    curves_from = _parse_curves_from(args.curves_from)
    figures = plot_curves(runs, out, from_step=curves_from)
    if runs.task.nunique() > 1:
        grid = os.path.join(out, "curves_tasks")
        figures += plot_task_grid(runs, grid, from_step=curves_from)
    figures += plot_final_returns(runs, out)
    with open(os.path.join(out, "summary.md"), "w") as f:
        f.write(f"Written by `{command_of(argv)}`.\n")
        for name, table in tables.items():
            body = markdown(table) if len(table) else EMPTY.get(name, "(no rows)")
            f.write(f"\n## {name}\n\n{body}\n")
    print(f"wrote {len(tables)} tables and {len(figures)} figures to {out}")


if __name__ == "__main__":
    main()
