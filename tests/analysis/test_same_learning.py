"""The check that two sets of runs learn the same (torchrl_cvae.analysis.same_learning), on small
synthetic runs."""

from __future__ import annotations

import json

import pytest

from tests.analysis.test_decision_rules import reaching_at, write_run
from torchrl_cvae.analysis import same_learning as sl
from torchrl_cvae.analysis.aggregate import load_runs


def _sides(tmp_path, steps_a, steps_b, algorithm_b="cvae_mbpo"):
    for seed, step in enumerate(steps_a):
        write_run(tmp_path / "a", "inverted_pendulum", "cvae_mbpo", seed, reaching_at(step))
    for seed, step in enumerate(steps_b):
        write_run(tmp_path / "b", "inverted_pendulum", algorithm_b, seed, reaching_at(step))
    return load_runs([str(tmp_path / "a")]), load_runs([str(tmp_path / "b")])


def test_steps_to_a_return_two_sided_separated_sides_are_changed(tmp_path):
    a, b = _sides(tmp_path, [1000, 1250, 1500, 1750, None], [3000, 3250, 3500, 3750, 4000])
    check = sl.same_learning(a, b, steps_to=140.0)
    assert check.runs == {0: 1000, 1: 1250, 2: 1500, 3: 1750, 4: 5250}  # never: 5,000 + 250
    assert (check.median_runs, check.median_against) == (1500, 3500)
    # four of a's five below all of b's, one above all: U = 5 of 25. Under the null each of the
    # 252 orderings is as likely; those with U <= 5 number 1 + 1 + 2 + 3 + 5 + 7 = 19 (the
    # partitions of 0..5 into at most five parts of at most 5), so two-sided p = 2 x 19 / 252
    assert check.p == pytest.approx(2 * 19 / 252)
    assert check.verdict == "no change found"
    a, b = _sides(tmp_path / "x", [1000, 1250, 1500, 1750, 2000], [3000, 3250, 3500, 3750, 4000])
    check = sl.same_learning(a, b, steps_to=140.0)
    assert check.p == pytest.approx(2 / 252)  # no overlap: the smallest two-sided p of 5 and 5
    assert check.verdict == "changed"
    # the other direction is the same test
    assert sl.same_learning(b, a, steps_to=140.0).p == pytest.approx(2 / 252)


def test_identical_sides_give_p_one(tmp_path):
    a, b = _sides(tmp_path, [1000, 2000, 3000], [1000, 2000, 3000])
    check = sl.same_learning(a, b, steps_to=140.0)
    assert check.p == pytest.approx(1.0) and check.verdict == "no change found"


def test_mean_return_from_a_step_by_hand(tmp_path):
    a, b = _sides(tmp_path, [1000, 4500], [2000])
    # reaching_at: 141 from the step on, 130 before; from 4,000 (5 evaluations: 4,000-5,000):
    # seed 0 all 141; seed 1 reaches at 4,500: 130, 130, 141, 141, 141
    check = sl.same_learning(a, b, mean_return_from=4000, mean_from=4000)
    assert check.runs == {0: pytest.approx(141.0), 1: pytest.approx((2 * 130 + 3 * 141) / 5)}
    assert check.metric == "mean return from 4000"
    assert check.beside["runs"]["mean_return_from_4000"] == pytest.approx(
        (141 + (2 * 130 + 3 * 141) / 5) / 2
    )
    assert check.beside["runs"]["last_return"] == {0: 141.0, 1: 141.0}
    assert check.beside["runs"]["wall_time"] == {0: None, 1: None}  # no such column here


def test_bad_inputs_are_refused_with_a_message(tmp_path):
    a, b = _sides(tmp_path, [1000], [1000], algorithm_b="mbpo")
    with pytest.raises(SystemExit, match=r"the two sides differ"):
        sl.same_learning(a, b, steps_to=140.0)
    with pytest.raises(ValueError, match="give one metric"):
        sl.same_learning(a, a)
    with pytest.raises(ValueError, match="give one metric"):
        sl.same_learning(a, a, steps_to=140.0, mean_return_from=500)
    write_run(tmp_path / "c", "inverted_pendulum", "mbpo", 0, reaching_at(None)[:5], "running")
    running = load_runs([str(tmp_path / "c")])
    with pytest.raises(SystemExit, match=r"not finished: .*mbpo/seed0 \(running\)"):
        sl.same_learning(running, b, steps_to=140.0)
    write_run(tmp_path / "e", "inverted_pendulum", "mbpo", 0, reaching_at(500))
    write_run(tmp_path / "e", "inverted_pendulum", "mbpo", 1, reaching_at(500), total_frames=2500)
    with pytest.raises(SystemExit, match=r"different budgets \[2500, 5000\]"):
        sl.same_learning(load_runs([str(tmp_path / "e")]), b, steps_to=140.0)
    write_run(tmp_path / "d", "inverted_pendulum", "mbpo", 0, reaching_at(500)[:5], "failed")
    failed = load_runs([str(tmp_path / "d")])
    assert sl.same_learning(failed, b, steps_to=140.0).runs == {0: 5250}  # counts as never
    with pytest.raises(SystemExit, match=r"failed runs have no mean return.*mbpo/seed0"):
        sl.same_learning(failed, b, mean_return_from=500)


def test_the_command_writes_the_table_and_the_json(tmp_path, capsys):
    _sides(tmp_path, [1000, 1250], [3000, 3250])
    out = tmp_path / "out"
    argv = [str(tmp_path / "a"), "--against", str(tmp_path / "b"), "--steps-to", "140",
            "--labels", "bf16", "fp32", "--out", str(out)]
    sl.main(argv)
    printed = capsys.readouterr().out
    assert "| bf16 | 2 | 1125 | 0:1000 1:1250 |" in printed and "**no change found**" in printed
    record = json.loads((out / "same_learning.json").read_text())
    assert record["labels"] == ["bf16", "fp32"] and record["runs"] == {"0": 1000.0, "1": 1250.0}
    assert "--steps-to 140" in record["command"]
    assert (out / "same_learning.md").read_text().startswith("```bash\n")
