"""Curve figures: the paper's panel and the IQM over seeds with its bootstrap interval."""

import numpy as np
import pandas as pd
import pytest

from torchrl_cvae.analysis import curve_figures
from torchrl_cvae.analysis.curve_figures import curve_table, iqm_with_interval


def test_iqm_is_the_mean_of_the_middle_half():
    # 8 seeds: the 2 lowest and 2 highest are trimmed, the IQM is the mean of 3, 4, 5, 6
    values = np.array([100.0, 6.0, 3.0, -50.0, 5.0, 4.0, 1.0, 8.0])
    iqm, low, high = iqm_with_interval(values, reps=500)
    assert iqm == pytest.approx((3 + 4 + 5 + 6) / 4)
    assert low <= iqm <= high


def test_the_interval_is_seeded_narrows_with_agreement_and_is_a_point_for_equal_seeds():
    spread = np.array([0.0, 10.0, 20.0, 30.0, 40.0])
    assert iqm_with_interval(spread, seed=3) == iqm_with_interval(spread, seed=3)
    _, low, high = iqm_with_interval(spread)
    _, low_close, high_close = iqm_with_interval(spread / 10)
    assert high_close - low_close == pytest.approx((high - low) / 10)
    assert iqm_with_interval(np.full(4, 7.0)) == (7.0, 7.0, 7.0)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="one value per seed"):
        iqm_with_interval(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="one value per seed"):
        iqm_with_interval(np.array([]))


def runs_frame():
    rows = []
    for seed, offset in enumerate([0.0, 1.0, 2.0, 30.0]):
        for step in (100, 200):
            rows.append(dict(task="t", algorithm="cvae_mbpo", seed=seed, env_steps=step,
                             **{"return": step / 100 + offset}))  # fmt: skip
    for seed in range(2):
        rows.append(dict(task="t", algorithm="sac", seed=seed, env_steps=200, **{"return": 5.0}))
    return pd.DataFrame(rows)


def test_curve_table_rows_per_algorithm_and_step():
    table = curve_table(runs_frame(), "return", reps=200).set_index(["algorithm", "env_steps"])
    row = table.loc[("cvae_mbpo", 200)]
    assert (row.seeds, row["min"], row["max"]) == (4, 2.0, 32.0)
    assert row["mean"] == pytest.approx((2 + 3 + 4 + 32) / 4)
    assert row.iqm == pytest.approx((3 + 4) / 2)  # 4 seeds: the middle two
    assert table.loc[("sac", 200)].seeds == 2


@pytest.fixture
def figures(monkeypatch):
    """The figures the functions draw, kept instead of saved."""
    kept = []
    monkeypatch.setattr(curve_figures, "save_figure", lambda fig, path, dpi: kept.append(fig) or [])
    return kept


def test_the_figure_has_both_panels_the_baseline_line_and_its_numbers(tmp_path, figures):
    written = curve_figures.plot_curves(runs_frame(), str(tmp_path), reps=200)
    assert written == [str(tmp_path / "curves_t.csv")]
    left, right = figures[0].axes
    for axis in (left, right):
        labels = [line.get_label() for line in axis.lines]
        assert labels == ["cvae_mbpo (4 seeds)", "sac (2 seeds)", "sac final"]
        assert axis.lines[-1].get_ydata()[0] == 5.0 and axis.lines[-1].get_linestyle() == "--"
    assert list(right.lines[0].get_ydata()) == pytest.approx([(2 + 3) / 2, (3 + 4) / 2])
    saved = pd.read_csv(tmp_path / "curves_t.csv")
    assert list(saved.columns) == [
        "algorithm", "env_steps", "seeds", "mean", "min", "max", "iqm", "iqm_low", "iqm_high",
    ]  # fmt: skip


def two_tasks_frame():
    other = runs_frame().assign(task="u")
    other = other[other.algorithm == "cvae_mbpo"]  # u has no SAC
    return pd.concat([runs_frame(), other.assign(**{"return": -other["return"]})])


def test_the_grid_sets_the_tasks_side_by_side_each_algorithm_in_one_colour(tmp_path, figures):
    grid = str(tmp_path / "g")
    written = curve_figures.plot_task_grid(two_tasks_frame(), grid, ["u", "t"], reps=200)
    assert written == [str(tmp_path / "g.csv")]
    axes = figures[0].axes
    assert len(axes) == 4  # 2 rows x 2 tasks, in the order asked
    assert [axes[i].get_title() for i in (0, 1)] == ["u", "t"]
    mean_u, mean_t, iqm_u, iqm_t = axes
    assert [line.get_label() for line in mean_u.lines] == ["cvae_mbpo (4 seeds)"]  # no sac line
    assert [line.get_label() for line in mean_t.lines][-1] == "sac final"
    colours = {axis.lines[0].get_color() for axis in axes}
    assert len(colours) == 1  # cvae_mbpo is the same colour in every panel
    assert list(iqm_u.lines[0].get_ydata()) == pytest.approx([-(2 + 3) / 2, -(3 + 4) / 2])
    saved = pd.read_csv(tmp_path / "g.csv")
    assert list(saved.columns[:3]) == ["task", "algorithm", "env_steps"]
    assert list(saved.task.unique()) == ["u", "t"]


def test_the_grid_refuses_a_task_without_runs(tmp_path):
    message = r"no runs of task\(s\) \['v'\]; the runs have \['t', 'u'\]"
    with pytest.raises(ValueError, match=message):
        curve_figures.plot_task_grid(two_tasks_frame(), str(tmp_path / "g"), ["t", "v"])
