"""Claim (b)'s decision rule (torchrl_cvae.analysis.claim_b) on small synthetic runs."""

from __future__ import annotations

import json

import pytest

from tests.analysis.test_decision_rules import STEPS, write_run
from torchrl_cvae.analysis import claim_b as cb
from torchrl_cvae.analysis.aggregate import load_runs


def _hopper(root, algorithm, ends, early=0.0):
    """One run per seed: ``early`` for the first 12 of its 20 evaluations, then its end value."""
    for seed, end in enumerate(ends):
        returns = [early] * (len(STEPS) - cb.END_EVALUATIONS) + [end] * cb.END_EVALUATIONS
        write_run(root, "hopper", algorithm, seed, returns)


def test_the_end_return_is_the_mean_of_the_last_eight_evaluations(tmp_path):
    write_run(tmp_path, "hopper", "sac", 0, list(range(1, 21)))  # returns 1..20
    assert cb.end_returns(load_runs([str(tmp_path)])) == {"sac": {0: pytest.approx(16.5)}}


def test_lower_is_supported_higher_contradicted_and_mixed_not_decided(tmp_path):
    _hopper(tmp_path / "a", "cvae_mbpo", [100, 110, 120, 130, 140])
    _hopper(tmp_path / "a", "sac", [200, 210, 220, 230, 240])
    comparisons, verdict, values = cb.claim_b(load_runs([str(tmp_path / "a")]))
    assert verdict == "supported"
    assert comparisons[0].p == pytest.approx(1 / 252)  # no overlap: the smallest one-sided p
    assert (comparisons[0].median_method, comparisons[0].median_other) == (120, 220)
    assert values["cvae_mbpo"] == {0: 100, 1: 110, 2: 120, 3: 130, 4: 140}
    _hopper(tmp_path / "b", "cvae_mbpo", [300, 310, 320, 330, 340])
    _hopper(tmp_path / "b", "sac", [200, 210, 220, 230, 240])
    assert cb.claim_b(load_runs([str(tmp_path / "b")]))[1] == "contradicted"
    _hopper(tmp_path / "c", "cvae_mbpo", [100, 215, 225, 300, 340])
    _hopper(tmp_path / "c", "sac", [200, 210, 220, 230, 240])
    _hopper(tmp_path / "c", "mbpo", [150, 160, 170, 180, 190])
    comparisons, verdict, _ = cb.claim_b(load_runs([str(tmp_path / "c")]))
    assert verdict == "not decided at this budget"
    assert [(c.method, c.other) for c in comparisons] == list(cb.PAIRS)  # the rule's comes first


def test_bad_inputs_are_refused_with_a_message(tmp_path):
    _hopper(tmp_path / "a", "cvae_mbpo", [100])
    with pytest.raises(SystemExit, match=r"no runs of \['sac'\]"):
        cb.claim_b(load_runs([str(tmp_path / "a")]))
    write_run(tmp_path / "b", "reacher", "sac", 0, [1.0] * 20)
    with pytest.raises(SystemExit, match=r"decided on Hopper; these runs are of \['reacher'\]"):
        cb.claim_b(load_runs([str(tmp_path / "b")]))
    write_run(tmp_path / "c", "hopper", "sac", 0, [1.0] * 5, state="running")
    with pytest.raises(SystemExit, match=r"not finished: .*sac/seed0 \(running\)"):
        cb.claim_b(load_runs([str(tmp_path / "c")]))
    write_run(tmp_path / "d", "hopper", "sac", 0, [1.0] * 20, state="failed")
    with pytest.raises(SystemExit, match=r"sac/seed0 failed: the rule has no end return"):
        cb.end_returns(load_runs([str(tmp_path / "d")]))
    write_run(tmp_path / "e", "hopper", "sac", 0, [1.0] * 7)
    with pytest.raises(SystemExit, match=r"7 evaluations, the rule averages the last 8"):
        cb.end_returns(load_runs([str(tmp_path / "e")]))


def test_the_command_writes_the_table_and_the_json(tmp_path, capsys):
    _hopper(tmp_path / "runs", "cvae_mbpo", [100, 110])
    _hopper(tmp_path / "runs", "sac", [200, 210])
    from torchrl_cvae.analysis.decide import main

    main(["b", str(tmp_path / "runs"), "--out", str(tmp_path / "out")])
    assert "**Verdict by the rule:** not decided at this budget." in capsys.readouterr().out
    record = json.loads((tmp_path / "out" / "claim_b.json").read_text())
    assert record["verdict"] == "not decided at this budget" and record["end_evaluations"] == 8
    assert record["alpha"] == 0.05 and record["comparisons"][0]["method"] == "cvae_mbpo"
    assert record["end_returns"]["sac"] == {"0": 200.0, "1": 210.0}
    assert (tmp_path / "out" / "claim_b.md").read_text().startswith("```bash\n")
