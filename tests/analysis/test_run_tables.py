"""The run tables of an aggregate: what each run cost and the code it ran on."""

import json
import math

import pytest
from tests.analysis.test_aggregate import sweep, write_run  # noqa: F401 (sweep: a fixture)

from torchrl_cvae.analysis.aggregate import load_runs
from torchrl_cvae.analysis.run_tables import COST_COLUMNS, run_costs, run_provenance


def test_costs_up_to_the_last_step_all_seeds_reached(tmp_path):
    seed0 = {
        "wall_time": [10, 20, 30],
        "time/rollout": [1.0, 1.0, 5.0],
        "model/rollout_kept_share": [0.5, 0.3, 0.1],
        "model/rollout_mean_length": [2.0, 4.0, 6.0],
    }
    seed1 = {
        "wall_time": [14, 28],
        "time/rollout": [2.0, 2.0],
        "model/rollout_kept_share": [0.2, 0.4],
        "model/rollout_mean_length": [1.0, 3.0],
    }
    write_run(tmp_path, "ip", "a", 0, [1, 2, 3], gate="macura", **seed0)
    write_run(tmp_path, "ip", "a", 1, [1, 2], gate="macura", **seed1)
    write_run(tmp_path, "ip", "sac", 0, [1, 2, 3], wall_time=[1, 2, 3])
    runs = load_runs([str(tmp_path)], columns=tuple(COST_COLUMNS.values()))
    costs = run_costs(runs).set_index("algorithm")
    gated_row, sac = costs.loc["a+macura(latent_gjs)"], costs.loc["sac"]
    assert (gated_row.seeds, gated_row.env_steps) == (2, 200)  # seed 1 stopped at 200
    assert (gated_row.wall_time_mean, gated_row.wall_time_min, gated_row.wall_time_max) == (
        24.0,
        20,
        28,
    )
    assert gated_row.rollout_seconds_mean == pytest.approx((2.0 + 4.0) / 2)
    assert gated_row.kept_share_mean == pytest.approx((0.4 + 0.3) / 2)
    assert gated_row.mean_length_mean == pytest.approx((3.0 + 2.0) / 2)
    assert sac.wall_time_mean == 3 and math.isnan(sac.rollout_seconds_mean)
    assert math.isnan(sac.kept_share_mean)


def test_provenance_names_each_runs_commits_in_order(sweep):
    run = sweep / "reacher" / "sac" / "seed1"
    records = [("a" * 40, False, "2.13.0"), ("b" * 40, True, "2.13.0"), ("b" * 40, True, "2.14.1")]
    lines = [
        json.dumps(dict(commit=c, dirty=d, versions={"torch": t, "torchrl": "0.14.1"}))
        for c, d, t in records
    ]
    lines[1:] = [  # the later starts record their CPU; the first is older than the field
        json.dumps({**json.loads(line), "cpu_capability": cpu})
        for line, cpu in zip(lines[1:], ("AVX2", "AVX512"))
    ]
    (run / "provenance.jsonl").write_text("\n".join(lines) + "\n")
    table = run_provenance(load_runs([str(sweep)])).set_index(
        ["task", "algorithm", "seed"]
    )
    row = table.loc[("reacher", "sac", 1)]
    assert (row.starts, row.commits, row.torch) == (3, "aaaaaaa bbbbbbb+dirty", "2.14.1")
    assert row.cpu == "not recorded AVX2 AVX512"
    older = table.loc[("reacher", "sac", 0)]
    assert (older.starts, older.commits, older.cpu) == (0, "not recorded", "not recorded")
    assert older.torch is None
