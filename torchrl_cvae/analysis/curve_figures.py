"""Learning-curve figures in the paper's style, with the IQM over seeds and its bootstrap interval.

The paper's curve figures (Figs. 9-11) show, per algorithm, the mean return over seeds against env
steps with the min-max band and SAC's converged return as a dashed line. Each figure here has that
panel on the left and, on the right, the interquartile mean (IQM) over seeds at each env step
with its 95 % percentile-bootstrap interval over seeds (Agarwal et al. 2021, "Deep Reinforcement
Learning at the Edge of the Statistical Precipice", arXiv:2108.13264): with 3-10 seeds the mean
and its min-max band are at the mercy of one seed, the IQM less so. The numbers behind both
panels are written beside the figure as ``<prefix>_<task>.csv``. :func:`plot_task_grid` sets
several tasks side by side in one figure, as Fig. 9 does. :func:`plot_final_returns` is the bar
chart of the paper's Fig. 10 (each algorithm's return at convergence), with the same two
statistics.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np
import pandas as pd
from scipy.stats import trim_mean

from torchrl_cvae.analysis.figure_files import save_figure, seeds_label

__all__ = [
    "curve_table",
    "final_returns",
    "iqm_with_interval",
    "plot_curves",
    "plot_final_returns",
    "plot_task_grid",
]


def iqm_with_interval(
    values: np.ndarray, reps: int = 2000, seed: int = 0, level: float = 0.95
) -> tuple[float, float, float]:
    """IQM of ``values`` (one per seed) and its percentile-bootstrap interval over seeds.

    The IQM is the mean of the middle 50 % (``scipy.stats.trim_mean(values, 0.25)``, as rliable's
    ``aggregate_iqm``); the interval resamples the seeds with replacement ``reps`` times from a
    ``numpy`` generator seeded with ``seed``, so the same values give the same interval.

    Examples:
        >>> iqm, low, high = iqm_with_interval(np.array([1.0, 2.0, 3.0, 4.0]))
        >>> iqm, low <= iqm <= high
        (2.5, True)
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 1 or len(values) == 0:
        raise ValueError(f"need a 1-d array of one value per seed, got shape {values.shape}")
    point = float(trim_mean(values, 0.25))
    picks = np.random.default_rng(seed).integers(0, len(values), size=(reps, len(values)))
    boots = trim_mean(values[picks], 0.25, axis=1)
    tail = (1 - level) / 2 * 100
    low, high = np.percentile(boots, [tail, 100 - tail])
    return point, float(low), float(high)


def curve_table(of_task: pd.DataFrame, value: str, reps: int = 2000) -> pd.DataFrame:
    """Per algorithm and env step: seeds, mean, min, max, IQM and its 95 % interval of ``value``.

    ``of_task`` has one row per run and evaluation (columns ``algorithm``, ``seed``,
    ``env_steps``, ``value``), as :func:`~torchrl_cvae.analysis.aggregate.load_runs` gives.
    """
    rows = []
    for (algorithm, step), group in of_task.groupby(["algorithm", "env_steps"]):
        values = group[value].to_numpy(dtype=float)
        iqm, low, high = iqm_with_interval(values, reps=reps)
        rows.append(
            dict(
                algorithm=algorithm,
                env_steps=int(step),
                seeds=len(values),
                mean=float(values.mean()),
                min=float(values.min()),
                max=float(values.max()),
                iqm=iqm,
                iqm_low=low,
                iqm_high=high,
            )
        )
    return pd.DataFrame(rows)


def _first_step(from_step: int | Mapping[str, int], task: str) -> int:
    """The first env step drawn for ``task``: one for every task, or per task (0 where unnamed)."""
    return from_step.get(task, 0) if isinstance(from_step, Mapping) else int(from_step)


def _colors(algorithms) -> dict[str, str]:
    """One colour per algorithm, the same in every panel and figure of a call."""
    return {a: f"C{i % 10}" for i, a in enumerate(sorted(set(algorithms)))}


def _draw_task(
    ax, ax_iqm, of_task: pd.DataFrame, table: pd.DataFrame, colors: dict, baseline, value
) -> None:
    """One task's two panels: the paper's (mean, min-max band) and the IQM with its interval,
    both with ``baseline``'s final mean over seeds dashed."""
    for algorithm, curve in table.groupby("algorithm"):
        label = f"{algorithm} ({seeds_label(int(curve.seeds.max()))})"
        color = colors[algorithm]
        ax.plot(curve.env_steps, curve["mean"], label=label, color=color)
        ax.fill_between(curve.env_steps, curve["min"], curve["max"], alpha=0.2, color=color)
        ax_iqm.plot(curve.env_steps, curve.iqm, color=color, label=label)
        ax_iqm.fill_between(curve.env_steps, curve.iqm_low, curve.iqm_high, alpha=0.2, color=color)
    if baseline in set(of_task.algorithm):
        base = of_task[of_task.algorithm == baseline]
        final = base[base.env_steps == base.groupby("seed").env_steps.transform("max")][value]
        for axis in (ax, ax_iqm):
            axis.axhline(final.mean(), ls="--", color="k", lw=1, label=f"{baseline} final")


def plot_curves(
    runs: pd.DataFrame,
    out_dir: str,
    baseline: str | None = "sac",
    value: str = "return",
    ylabel: str = "evaluation return",
    prefix: str = "curves",
    from_step: int | Mapping[str, int] = 0,
    reps: int = 2000,
) -> list[str]:
    """One figure per task (``value`` against env steps, from ``from_step`` on, past a long random
    phase say; one step for every task or a ``{task: step}`` mapping): left, the paper's panel
    (mean over seeds, min-max band, ``baseline``'s final mean dashed); right, the IQM over seeds
    with its 95 % bootstrap interval. Writes
    ``<prefix>_<task>.png``, ``.pdf`` and ``.csv`` (:func:`curve_table`); returns the files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = _colors(runs.algorithm)
    written = []
    for task, of_task in runs.groupby("task"):
        shown = of_task[of_task.env_steps >= _first_step(from_step, task)]
        shown = shown.dropna(subset=[value])
        table = curve_table(shown, value, reps=reps)
        fig, (ax, ax_iqm) = plt.subplots(1, 2, figsize=(9.0, 3.6), sharey=True)
        _draw_task(ax, ax_iqm, of_task, table, colors, baseline, value)
        ax.set(xlabel="env steps", ylabel=ylabel, title=f"{task}: mean, min-max")
        ax_iqm.set(xlabel="env steps", title="IQM, 95 % bootstrap interval")
        ax.legend(fontsize=7)
        written += _save(fig, table, os.path.join(out_dir, f"{prefix}_{task}"))
    return written


def plot_task_grid(
    runs: pd.DataFrame,
    path: str,
    tasks: list[str] | None = None,
    baseline: str | None = "sac",
    value: str = "return",
    ylabel: str = "evaluation return",
    from_step: int | Mapping[str, int] = 0,
    reps: int = 2000,
) -> list[str]:
    """Several tasks in one figure, as the paper's Fig. 9 sets its tasks side by side: a column
    per task (``tasks``, in that order; default: every task of ``runs``, sorted), the paper's
    panel above and the IQM with its 95 % bootstrap interval below, each algorithm in the same
    colour throughout, each from ``from_step`` on (as in :func:`plot_curves`). Writes
    ``path.png``, ``.pdf`` and ``path.csv`` (:func:`curve_table`'s
    rows with a ``task`` column); returns the files.

    Examples:
        >>> import tempfile
        >>> runs = pd.DataFrame(dict(task=["a", "a", "b", "b"], algorithm="sac", seed=0,
        ...                          env_steps=[1, 2, 1, 2], **{"return": [0.0, 1.0, 2.0, 3.0]}))
        >>> with tempfile.TemporaryDirectory() as out:
        ...     [os.path.basename(f) for f in plot_task_grid(runs, f"{out}/fig9", reps=10)]
        ['fig9.png', 'fig9.pdf', 'fig9.csv']
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    present = sorted(set(runs.task))
    tasks = present if tasks is None else list(tasks)
    missing = [t for t in tasks if t not in present]
    if missing or not tasks:
        raise ValueError(f"no runs of task(s) {missing or tasks}; the runs have {present}")
    colors = _colors(runs.algorithm)
    fig, axes = plt.subplots(2, len(tasks), figsize=(3.6 * len(tasks), 6.4), squeeze=False)
    tables = []
    for column, task in enumerate(tasks):
        of_task = runs[runs.task == task]
        shown = of_task[of_task.env_steps >= _first_step(from_step, task)]
        shown = shown.dropna(subset=[value])
        table = curve_table(shown, value, reps=reps)
        ax, ax_iqm = axes[0, column], axes[1, column]
        _draw_task(ax, ax_iqm, of_task, table, colors, baseline, value)
        ax.set(title=task)
        ax_iqm.set(xlabel="env steps")
        ax.legend(fontsize=6)
        tables.append(table.assign(task=task))
    axes[0, 0].set_ylabel(f"{ylabel}: mean, min-max")
    axes[1, 0].set_ylabel("IQM, 95 % bootstrap interval")
    table = pd.concat(tables, ignore_index=True)
    return _save(fig, table[["task", *table.columns[:-1]]], path)


def _save(fig, table: pd.DataFrame, path: str) -> list[str]:
    """``path.png``, ``.pdf`` and the numbers behind them, ``path.csv``."""
    fig.tight_layout()
    table.to_csv(f"{path}.csv", index=False)
    return [*save_figure(fig, path, dpi=150), f"{path}.csv"]


def final_returns(of_task: pd.DataFrame, value: str = "return", reps: int = 2000) -> pd.DataFrame:
    """Per algorithm, :func:`curve_table`'s statistics of ``value`` at the last evaluation step
    that all of its seeds reached (its runs' end when they finished)."""
    rows = []
    for algorithm, runs in of_task.dropna(subset=[value]).groupby("algorithm"):
        last = int(runs.groupby("seed").env_steps.max().min())
        rows.append(curve_table(runs[runs.env_steps == last], value, reps=reps))
    return pd.concat(rows, ignore_index=True)


def plot_final_returns(
    runs: pd.DataFrame,
    out_dir: str,
    value: str = "return",
    ylabel: str = "evaluation return",
    prefix: str = "final",
    reps: int = 2000,
) -> list[str]:
    """One bar chart per task (the paper's Fig. 10b): each algorithm's mean ``value`` at the end
    (:func:`final_returns`) with its min-max range, and beside it the IQM with its 95 % bootstrap
    interval. Writes ``<prefix>_<task>.png``, ``.pdf`` and ``.csv``; returns the files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for task, of_task in runs.groupby("task"):
        table = final_returns(of_task, value, reps=reps)
        x = np.arange(len(table))
        fig, ax = plt.subplots(figsize=(1.2 + 1.1 * len(table), 3.6))
        bars = (  # (offset, centre, low, high, colour, label)
            (-0.2, table["mean"], table["min"], table["max"], "C0", "mean, min-max"),
            (0.2, table.iqm, table.iqm_low, table.iqm_high, "C1", "IQM, 95 % interval"),
        )
        for offset, centre, low, high, color, label in bars:
            ax.bar(x + offset, centre, width=0.4, color=color, label=label)
            ax.errorbar(
                x + offset, centre, yerr=[centre - low, high - centre], fmt="none", color="k",
                capsize=3,
            )
        ticks = [
            f"{a}\n{seeds_label(n)}, {s:,}"
            for a, n, s in zip(table.algorithm, table.seeds, table.env_steps)
        ]
        ax.set_xticks(x, ticks, fontsize=7)
        ax.set(ylabel=ylabel, title=f"{task}: return at the end")
        ax.legend(fontsize=7)
        written += _save(fig, table, os.path.join(out_dir, f"{prefix}_{task}"))
    return written
