"""The aggregation of a sweep, on synthetic run folders whose answers are known."""

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from tests._helpers import run_script

ROOT = Path(__file__).resolve().parents[2]

from torchrl_cvae.analysis import aggregate, curve_figures

# returns[task][algorithm][seed] at env steps 100, 200, 300
RETURNS = {
    "inverted_pendulum": {
        "cvae_mbpo": {0: [150, 150, 150], 1: [20, 145, 150], 2: [10, 30, 60]},
        "sac": {0: [5, 10, 20], 1: [6, 12, 30], 2: [7, 14, 40]},
    },
    "reacher": {
        "cvae_mbpo": {0: [-50, -20, -5], 1: [-60, -30, -10], 2: [-40, -20, -4]},
        "sac": {0: [-70, -60, -50], 1: [-80, -60, -45], 2: [-90, -70, -55]},
    },
}


def write_run(
    root,
    task,
    algorithm,
    seed,
    returns,
    steps=(100, 200, 300),
    gate=None,
    signal=None,
    variant=None,
    **columns,
):
    name = "_".join(part for part in (algorithm, gate, signal, variant) if part is not None)
    run = root / task / name / f"seed{seed}"
    run.mkdir(parents=True)
    gate_yaml = "null" if gate is None else f"\n  name: {gate}\n  signal: {signal or 'null'}"
    gate_yaml += "\nmodel:\n  name: cvae"
    variant_yaml = "" if variant is None else f"variant: {variant}\n"  # old runs have no key
    (run / "config.yaml").write_text(
        f"seed: {seed}\ntask:\n  name: {task}\nalgorithm:\n  name: {algorithm}\ngate: {gate_yaml}\n"
        + variant_yaml
    )
    pd.DataFrame(
        {"env_steps": steps[: len(returns)], "eval/return_mean": returns, **columns}
    ).assign(epoch=1).to_csv(run / "metrics.csv", index=False)


@pytest.fixture
def sweep(tmp_path):
    for task, algorithms in RETURNS.items():
        for algorithm, seeds in algorithms.items():
            for seed, returns in seeds.items():
                write_run(tmp_path, task, algorithm, seed, returns)
    return tmp_path


def test_returns_at_fixed_steps(sweep):
    runs = aggregate.load_runs([str(sweep)])
    assert len(runs) == 2 * 2 * 3 * 3
    table = aggregate.returns_at(runs, [200]).set_index(["task", "algorithm"])
    row = table.loc[("inverted_pendulum", "cvae_mbpo")]
    assert (row["mean"], row["min"], row["max"], row.seeds) == (pytest.approx(325 / 3), 30, 150, 3)
    assert row["std"] == pytest.approx(np.std([150, 145, 30], ddof=1))


def test_steps_to_threshold_counts_the_seeds_that_never_reach_it(sweep):
    runs = aggregate.load_runs([str(sweep)])
    table = aggregate.steps_to_threshold(runs, {"inverted_pendulum": 140.0})
    assert set(table.task) == {"inverted_pendulum"}  # reacher has no threshold
    row = table.set_index("algorithm").loc["cvae_mbpo"]
    assert row.reached == "2/3" and row.per_seed == "0:100 1:200 2:never<=300"
    assert (row.median_steps, row.mean_steps_of_reached) == (200.0, 150.0)
    sac = table.set_index("algorithm").loc["sac"]
    assert sac.reached == "0/3" and math.isinf(sac.median_steps)


def test_iqm_on_normalised_final_returns_by_hand(sweep):
    runs = aggregate.load_runs([str(sweep)])
    scores, steps, seeds = aggregate.normalized_scores(runs)
    assert steps == {"inverted_pendulum": 300, "reacher": 300}
    assert seeds == {"cvae_mbpo": 3, "sac": 3}
    # inverted_pendulum at 300: all runs span 20..150; reacher: -55..-4
    ip = (np.array([150, 150, 60]) - 20) / 130
    re = (np.array([-5, -10, -4]) + 55) / 51
    np.testing.assert_allclose(scores["cvae_mbpo"], np.stack([ip, re], 1))
    table = aggregate.iqm_table(runs, reps=2000).set_index("algorithm")
    assert (table["at_steps"] == "inverted_pendulum:300 reacher:300").all()
    middle_four = np.sort(np.concatenate([ip, re]))[1:-1]  # 25% cut of 6 values: 1 each side
    assert table.loc["cvae_mbpo", "iqm"] == pytest.approx(middle_four.mean())
    for algorithm in ("cvae_mbpo", "sac"):
        low, iqm, high = table.loc[algorithm, ["ci_low", "iqm", "ci_high"]]
        assert 0 <= low <= iqm <= high <= 1
    assert table.loc["sac", "ci_high"] < table.loc["cvae_mbpo", "ci_low"]
    halfway, _, _ = aggregate.normalized_scores(runs, fraction=0.5)  # at step 100 (150 is none)
    ip = (np.array([150, 20, 10]) - 5) / 145
    np.testing.assert_allclose(halfway["cvae_mbpo"][:, 0], ip)


def test_iqm_table_names_a_task_where_every_run_ties(tmp_path):
    # every run at 150 by step 300: min-max normalisation has no range there, each run scores 0,
    # and the table says the task tied rather than leave a reader an IQM of 0 to take as the worst
    returns = {"a": {0: [10, 150, 150], 1: [20, 90, 150]}, "b": {0: [5, 40, 150]}}
    for algorithm, seeds in returns.items():
        for seed, returns in seeds.items():
            write_run(tmp_path, "inverted_pendulum", algorithm, seed, returns)
    runs = aggregate.load_runs([str(tmp_path)])
    table = aggregate.iqm_table(runs, fractions=(0.67, 1.0), reps=200)
    end = table[table.at_steps == "inverted_pendulum:300"]
    assert (end.tied == "inverted_pendulum").all() and (end.iqm == 0).all()
    assert (table[table.at_steps == "inverted_pendulum:200"].tied == "").all()  # 40 to 150


def test_iqm_intervals_are_the_same_each_time(sweep):
    # rliable's bootstrap draws from NumPy's global generator: the table seeds it, then restores it
    runs = aggregate.load_runs([str(sweep)])
    np.random.seed(123)
    first = aggregate.iqm_table(runs, reps=500)
    after = np.random.random()
    np.random.seed(7)
    pd.testing.assert_frame_equal(first, aggregate.iqm_table(runs, reps=500))
    np.random.seed(123)
    assert np.random.random() == after  # the caller's global stream is left as it was


def test_iqm_takes_each_algorithms_seeds_at_the_last_step_all_reached(tmp_path):
    write_run(tmp_path, "reacher", "a", 0, [1, 2, 3])
    write_run(tmp_path, "reacher", "a", 1, [1, 2])  # stopped at 200
    write_run(tmp_path, "reacher", "b", 0, [0, 0, 0])
    write_run(tmp_path, "reacher", "b", 1, [4, 4, 4])
    write_run(tmp_path, "reacher", "b", 2, [9, 9, 9])  # b has a third seed, a does not
    write_run(tmp_path, "ip", "a", 5, [5])  # a's only ip seed is none of its reacher seeds
    write_run(tmp_path, "ip", "b", 1, [5])
    runs = aggregate.load_runs([str(tmp_path)])
    with pytest.raises(ValueError, match="with a seed common to all its tasks"):
        aggregate.normalized_scores(runs)
    with pytest.raises(ValueError, match="at least one task that every algorithm ran"):
        aggregate.normalized_scores(runs[(runs.task == "ip") == (runs.algorithm == "b")])
    scores, steps, seeds = aggregate.normalized_scores(runs[runs.task == "reacher"])
    assert seeds == {"a": 2, "b": 3} and steps == {"reacher": 200}
    np.testing.assert_allclose(scores["a"][:, 0], [2 / 9, 2 / 9])  # at 200: a = 2, 2
    np.testing.assert_allclose(scores["b"][:, 0], [0.0, 4 / 9, 1.0])  # b = 0, 4, 9


def test_the_same_seed_twice_is_refused(tmp_path):
    write_run(tmp_path / "x", "reacher", "a", 0, [1])
    write_run(tmp_path / "y", "reacher", "a", 0, [1])
    with pytest.raises(SystemExit, match="reacher/a seed 0 appears in more than one run folder"):
        aggregate.load_runs([str(tmp_path)])


def test_a_gated_or_changed_run_is_its_own_method(tmp_path):
    runs = {  # label: how the run was configured
        "a": {},
        "a+macura(latent_gjs)": dict(gate="macura"),  # a config of before the signal was written
        "a+macura(decoder_variance)": dict(gate="macura", signal="decoder_variance"),
        "a:k10": dict(variant="k10"),
        "a+macura(latent_gjs):dv": dict(gate="macura", variant="dv"),
    }
    for value, how in enumerate(runs.values()):
        write_run(tmp_path, "reacher", "a", 0, [value], **how)
    loaded = aggregate.load_runs([str(tmp_path)])
    assert dict(zip(loaded.algorithm, loaded["return"])) == {k: i for i, k in enumerate(runs)}


def test_label_tells_the_same_algorithm_from_two_experiments_apart(tmp_path):
    write_run(tmp_path / "single", "reacher", "a", 0, [1])
    write_run(tmp_path / "stacked", "reacher", "a", 0, [2])
    write_run(tmp_path / "stacked", "reacher", "a", 1, [3], variant="k10")  # its own variant wins
    single, stacked = str(tmp_path / "single"), str(tmp_path / "stacked")
    loaded = aggregate.load_runs([single, stacked], variants={stacked: "stacked"})
    assert sorted(zip(loaded.algorithm, loaded["return"])) == [
        ("a", 1),
        ("a:k10", 3),
        ("a:stacked", 2),
    ]
    with pytest.raises(SystemExit, match="not aggregated"):
        aggregate.load_runs([single], variants={stacked: "stacked"})
    with pytest.raises(SystemExit, match="PATH=VARIANT"):
        aggregate.main([single, "--label", "stacked"])


def test_curves_can_start_past_a_random_phase(sweep, tmp_path, monkeypatch):
    figures = []
    monkeypatch.setattr(
        curve_figures, "save_figure", lambda fig, path, dpi: figures.append(fig) or []
    )
    curve_figures.plot_curves(aggregate.load_runs([str(sweep)]), str(tmp_path), from_step=200)
    lines = [
        line for fig in figures for line in fig.axes[0].lines if line.get_label() != "sac final"
    ]
    assert len(lines) == 4 and all(min(line.get_xdata()) == 200 for line in lines)
    figures.clear()  # per task: reacher from 200, inverted_pendulum (not named) from the start
    curve_figures.plot_curves(
        aggregate.load_runs([str(sweep)]), str(tmp_path), from_step={"reacher": 200}
    )
    starts = {
        fig.axes[0].get_title().split(":")[0]: {
            min(line.get_xdata()) for line in fig.axes[0].lines if line.get_label() != "sac final"
        }
        for fig in figures
    }
    assert starts == {"inverted_pendulum": {100}, "reacher": {200}}


def test_curves_from_and_thresholds_read_task_values_and_refuse_bad_ones():
    assert aggregate._parse_curves_from(["5250"]) == 5250
    assert aggregate._parse_curves_from(["reacher=5250", "pusher=5000"]) == {
        "reacher": 5250,
        "pusher": 5000,
    }
    thresholds = aggregate._parse_thresholds(["reacher=-20"])
    assert thresholds == {"inverted_pendulum": 140, "reacher": -20}
    with pytest.raises(SystemExit, match=r"--curves-from 'x': write an env step, e.g. 5250"):
        aggregate._parse_curves_from(["x"])
    for bad in (["reacher=5250", "5000"], ["reacher=later"], ["=5"]):
        with pytest.raises(SystemExit, match=r"write task=value, e.g. reacher=5250"):
            aggregate._parse_curves_from(bad)
    with pytest.raises(SystemExit, match=r"--threshold 'reacher=high': write task=value"):
        aggregate._parse_thresholds(["reacher=high"])


def test_curve_labels_count_each_algorithms_seeds(tmp_path, monkeypatch):
    write_run(tmp_path, "reacher", "cvae_mbpo", 0, [-50, -20])
    for seed in (0, 1):
        write_run(tmp_path, "reacher", "mbpo", seed, [-60, -30])
    figures = []
    monkeypatch.setattr(
        curve_figures, "save_figure", lambda fig, path, dpi: figures.append(fig) or []
    )
    curve_figures.plot_curves(aggregate.load_runs([str(tmp_path)]), str(tmp_path))
    labels = [line.get_label() for line in figures[0].axes[0].lines]
    assert labels == ["cvae_mbpo (1 seed)", "mbpo (2 seeds)"]


@pytest.mark.slow  # trains a run (or runs the command end to end)
def test_final_returns_take_each_algorithms_last_step_all_its_seeds_reached(tmp_path):
    write_run(tmp_path, "reacher", "a", 0, [1, 2, 3])
    write_run(tmp_path, "reacher", "a", 1, [5, 7])  # stopped at 200: a's end is 200
    write_run(tmp_path, "reacher", "b", 0, [0, 0, 9])
    table = curve_figures.final_returns(aggregate.load_runs([str(tmp_path)]), reps=100)
    a, b = (table[table.algorithm == name].iloc[0] for name in ("a", "b"))
    assert (a.env_steps, a.seeds, a["mean"], a["min"], a["max"]) == (200, 2, 4.5, 2, 7)
    assert (b.env_steps, b.seeds, b["mean"]) == (300, 1, 9)


def test_the_command_writes_tables_figures_and_summary(sweep, tmp_path):
    out = tmp_path / "out"
    done = run_script("torchrl_cvae.analysis.aggregate", sweep, "--out", out, "--reps", "500")
    assert done.returncode == 0, done.stderr
    names = ("returns_at_steps.csv", "steps_to_threshold.csv", "iqm.csv", "costs.csv")
    names += ("provenance.csv",)
    for name in (*names, "summary.md"):
        assert (out / name).stat().st_size > 0
    for task in RETURNS:
        for ext in ("png", "pdf"):
            assert (out / f"curves_{task}.{ext}").stat().st_size > 1000
            assert (out / f"final_{task}.{ext}").stat().st_size > 1000
    assert set(pd.read_csv(out / "curves_tasks.csv").task) == set(RETURNS)  # two tasks: one grid
    summary = (out / "summary.md").read_text()
    assert "| inverted_pendulum | cvae_mbpo | 140 | 2/3 |" in summary
    assert summary.startswith("Written by `python ")
    assert (
        "no run folders" in run_script("torchrl_cvae.analysis.aggregate", tmp_path / "none").stderr
    )
    one = tmp_path / "one_task"
    run_script("torchrl_cvae.analysis.aggregate", sweep / "reacher", "--out", one, "--reps", "500")
    assert "(no task of these runs has a threshold" in (one / "summary.md").read_text()
    assert not (one / "curves_tasks.png").exists()
