"""What a part of a decision rule settles (torchrl_cvae.analysis.interim_rules), on synthetic runs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tests.analysis.test_decision_rules import reaching_at, write_run
from torchrl_cvae.analysis import decision_rules as dr
from torchrl_cvae.analysis.aggregate import load_runs
from torchrl_cvae.analysis.decide import main
from torchrl_cvae.analysis.interim_rules import FAMILY, interim, settles


def test_the_families_are_the_rules():
    assert FAMILY == {"a": 8, "c": 3}  # 4 baselines x 2 tasks; 3 tasks


def test_settles_at_its_bounds_by_hand():
    assert settles(0.05 / 8, 8) == "rejects"
    assert settles(0.0063, 8) == "open"
    assert settles(0.05, 8) == "open"  # Holm's adjusted p can be the raw p: p <= alpha rejects
    assert settles(0.0501, 8) == "cannot reject"
    assert settles(0.05, 1) == "rejects"  # a family of one: the raw test


def test_what_it_settles_holds_whatever_the_rest_of_the_family_gives():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        m = int(rng.integers(2, 9))
        known = float(rng.choice([rng.uniform(0, 0.1), rng.uniform(0, 0.01)]))
        rest = rng.uniform(0, 1, m - 1) ** rng.uniform(0.2, 6)  # from all small to all large
        adjusted = dr.holm([known, *rest])[0]
        if settles(known, m) == "rejects":
            assert adjusted <= dr.ALPHA
        elif settles(known, m) == "cannot reject":
            assert adjusted > dr.ALPHA


def _ip_runs(tmp_path, seeds=8):
    for seed in range(seeds):
        write_run(tmp_path, "inverted_pendulum", "cvae_mbpo", seed, reaching_at(500))
        write_run(tmp_path, "inverted_pendulum", "mbpo", seed, reaching_at(3000))
        write_run(tmp_path, "inverted_pendulum", "ampo", seed, reaching_at(None))
        write_run(tmp_path, "inverted_pendulum", "sac", seed, reaching_at(500))  # a tie
        write_run(tmp_path, "inverted_pendulum", "ddpg", seed, reaching_at(250))  # faster
    return load_runs([str(tmp_path)])


def test_claim_a_on_one_task_gives_raw_p_what_they_settle_and_no_verdict(tmp_path):
    comparisons, notes = interim(_ip_runs(tmp_path), "a", ["inverted_pendulum"])
    mbpo, *_, ddpg = comparisons
    assert mbpo.p == pytest.approx(dr._test("", np.full(8, 500), np.full(8, 3000), "").p)
    assert all(math.isnan(c.p_holm) and math.isnan(c.p_reverse_holm) for c in comparisons)
    assert [settles(c.p, 8) for c in comparisons] == [
        "rejects",
        "rejects",
        "cannot reject",
        "cannot reject",
    ]
    assert settles(ddpg.p_reverse, 8) == "rejects"
    assert notes == [
        "No verdict: the rule's comparisons on reacher are still to run.",
        (
            "*Supported* is ruled out: sac on inverted_pendulum, ddpg on inverted_pendulum "
            "cannot reject."
        ),
        "*Contradicted* against ddpg on inverted_pendulum, whatever the rest give.",
    ]


def test_claim_c_without_swimmer_waits_for_it(tmp_path):
    for seed in range(6):
        write_run(tmp_path, "inverted_pendulum", "cvae_mbpo", seed, reaching_at(2000))
        write_run(tmp_path, "inverted_pendulum", "cvae_no_adapt", seed, reaching_at(500))
    comparisons, notes = interim(load_runs([str(tmp_path)]), "c", ["inverted_pendulum"])
    assert [c.other for c in comparisons] == ["cvae_no_adapt"]
    assert notes == [
        "No verdict: the rule's comparisons on reacher, swimmer are still to run.",
        "The rule decides on Swimmer, whose runs are to come.",
        "*Supported* is ruled out: the reverse test rejects on cvae_no_adapt on inverted_pendulum.",
    ]


def test_it_refuses_a_whole_rule_a_task_outside_it_and_claim_e(tmp_path):
    runs = _ip_runs(tmp_path)
    with pytest.raises(SystemExit, match="every task of claim \\(c\\)'s rule is given"):
        interim(runs, "c", ["inverted_pendulum", "reacher", "swimmer"])
    with pytest.raises(SystemExit, match=r"tasks \['inverted_pendulum', 'reacher'\]; not \['hop"):
        interim(runs, "a", ["hopper"])
    with pytest.raises(SystemExit, match="for claims \\['a', 'c'\\], not 'e'"):
        interim(runs, "e", ["reacher"])
    with pytest.raises(SystemExit, match="--interim reads claims a and c on the tasks given"):
        main(["a", str(tmp_path), "--interim"])


def test_the_command_writes_a_table_without_a_verdict_and_strict_json(tmp_path, capsys):
    _ip_runs(tmp_path / "runs")
    out = tmp_path / "out"
    argv = ["a", str(tmp_path / "runs"), "--tasks", "inverted_pendulum", "--interim"]
    main([*argv, "--out", str(out)])
    printed = capsys.readouterr().out
    assert "Verdict" not in printed and "| inverted_pendulum | `mbpo` | 8, 8 |" in printed
    text = (out / "claim_a_interim.json").read_text()
    saved = json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in the JSON"))
    assert saved["family"] == 8 and saved["alpha"] == 0.05
    assert [c["other"] for c in saved["comparisons"]] == ["mbpo", "ampo", "sac", "ddpg"]
    assert "p_holm" not in saved["comparisons"][0]
    assert saved["probability_of_improvement"]["ampo"]["point"] == 1.0  # never reached: lower
    assert (out / "claim_a_interim.md").read_text().startswith("```bash\n")
