"""The claims' decision rules (torchrl_cvae.analysis.decision_rules) on small synthetic runs."""

from __future__ import annotations

import json
import math

import pandas as pd
import pytest
from scipy import stats

from torchrl_cvae.analysis import decision_rules as dr
from torchrl_cvae.analysis.aggregate import load_runs

STEPS = list(range(250, 5001, 250))


def write_run(root, task, algorithm, seed, returns, state="finished", total_frames=5000):
    run_dir = root / task / algorithm / f"seed{seed}"
    run_dir.mkdir(parents=True)
    (run_dir / "config.yaml").write_text(
        f"task:\n  name: {task}\nalgorithm:\n  name: {algorithm}\nseed: {seed}\n"
        f"total_frames: {total_frames}\neval_every: 250\n"
    )
    pd.DataFrame({"env_steps": STEPS[: len(returns)], "eval/return_mean": returns}).to_csv(
        run_dir / "metrics.csv", index=False
    )
    (run_dir / "status.json").write_text(json.dumps({"state": state}))


def reaching_at(step: int, task="inverted_pendulum") -> list[float]:
    """Returns that first reach the task's threshold at ``step`` (never if step is None)."""
    level = dr.THRESHOLDS[task]
    return [level + 1.0 if step is not None and s >= step else level - 10.0 for s in STEPS]


def test_holm_matches_the_step_down_by_hand():
    # sorted 0.01, 0.03, 0.04 -> 3 x 0.01, 2 x 0.03, 1 x 0.04 = 0.03, 0.06, 0.04 -> 0.03, 0.06, 0.06
    assert dr.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert dr.holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])  # capped at 1
    assert dr.holm([0.02]) == [0.02]


def test_steps_to_threshold_counts_never_and_failed_as_the_budget_plus_one_evaluation(tmp_path):
    write_run(tmp_path, "inverted_pendulum", "cvae_mbpo", 0, reaching_at(1000))
    write_run(tmp_path, "inverted_pendulum", "cvae_mbpo", 1, reaching_at(None))
    write_run(tmp_path, "inverted_pendulum", "cvae_mbpo", 2, reaching_at(500)[:4], state="failed")
    table = dr.steps_to_threshold(load_runs([str(tmp_path)]), 140.0)
    assert table.steps.tolist() == [1000, math.inf, math.inf]  # seed 2 reached 500, then failed
    assert dr.ranked_steps(table, 5000).tolist() == [1000, 5250, 5250]
    assert dr.ranked_steps(table, 750).tolist() == [1000, 1000, 1000]  # read at 750: none by then


def test_a_run_still_going_stops_the_rule_with_its_folder(tmp_path):
    write_run(tmp_path, "inverted_pendulum", "cvae_mbpo", 0, reaching_at(1000))
    write_run(tmp_path, "inverted_pendulum", "mbpo", 0, reaching_at(None)[:5], state="running")
    with pytest.raises(SystemExit, match=r"not finished: .*mbpo/seed0 \(running\)"):
        dr.steps_to_threshold(load_runs([str(tmp_path)]), 140.0)


def test_every_comparison_the_rule_names_needs_runs(tmp_path):
    for algorithm in ("cvae_mbpo", "mbpo", "sac"):
        write_run(tmp_path, "inverted_pendulum", algorithm, 0, reaching_at(1000))
    runs = load_runs([str(tmp_path)])
    with pytest.raises(SystemExit, match=r"not given: ampo on inverted_pendulum, ddpg on "):
        dr.claim_a(runs, ("inverted_pendulum",))
    with pytest.raises(
        SystemExit, match=r"ddpg on inverted_pendulum, cvae_mbpo on reacher, mbpo on reacher"
    ):
        dr.claim_a(runs)  # the rule's tasks: InvertedPendulum and Reacher


def test_claim_a_supported_only_when_every_comparison_rejects(tmp_path):
    for seed in range(10):
        write_run(
            tmp_path, "inverted_pendulum", "cvae_mbpo", seed, reaching_at(500 + 250 * (seed % 3))
        )
        write_run(tmp_path, "inverted_pendulum", "mbpo", seed, reaching_at(2000 + 250 * (seed % 4)))
        for never in ("ampo", "sac", "ddpg"):
            write_run(tmp_path, "inverted_pendulum", never, seed, reaching_at(None))
    comparisons, verdict = dr.claim_a(load_runs([str(tmp_path)]), ("inverted_pendulum",))
    assert [c.other for c in comparisons] == ["mbpo", "ampo", "sac", "ddpg"]
    assert verdict == "supported"
    _, _, sac, _ = comparisons
    cvae = [500, 750, 1000, 500, 750, 1000, 500, 750, 1000, 500]  # by hand: seed % 3
    assert sac.p == stats.mannwhitneyu(cvae, [5250] * 10, alternative="less").pvalue
    assert (sac.median_method, sac.median_other, sac.n_method, sac.n_other) == (750, 5250, 10, 10)
    assert [c.p_holm for c in comparisons] == dr.holm([c.p for c in comparisons])
    assert min(c.p_holm for c in comparisons) == pytest.approx(4 * min(c.p for c in comparisons))


def test_claim_a_is_contradicted_by_a_faster_baseline_and_undecided_on_a_tie(tmp_path):
    for seed in range(8):
        write_run(tmp_path, "inverted_pendulum", "cvae_mbpo", seed, reaching_at(2500))
        write_run(tmp_path, "inverted_pendulum", "sac", seed, reaching_at(500))
        for tie in ("mbpo", "ampo", "ddpg"):
            write_run(tmp_path, "inverted_pendulum", tie, seed, reaching_at(2500))
    comparisons, verdict = dr.claim_a(load_runs([str(tmp_path)]), ("inverted_pendulum",))
    assert verdict == "contradicted against sac on inverted_pendulum"
    tie = next(c for c in comparisons if c.other == "mbpo")
    assert not tie.rejects and not tie.reverse_rejects


def test_claim_c_is_decided_on_swimmer(tmp_path):
    for seed in range(6):
        write_run(tmp_path, "swimmer", "cvae_mbpo", seed, reaching_at(1000, "swimmer"))
        write_run(tmp_path, "swimmer", "cvae_no_adapt", seed, reaching_at(None, "swimmer"))
        write_run(tmp_path, "inverted_pendulum", "cvae_mbpo", seed, reaching_at(1000))
        write_run(tmp_path, "inverted_pendulum", "cvae_no_adapt", seed, reaching_at(1000))
    runs = load_runs([str(tmp_path)])
    comparisons, verdict = dr.claim_c(runs, ("inverted_pendulum", "swimmer"))
    assert [c.task for c in comparisons] == ["inverted_pendulum", "swimmer"]
    assert verdict == "supported"  # Swimmer rejects; no task's reverse test does
    with pytest.raises(SystemExit, match="decided on Swimmer"):
        dr.claim_c(runs, ("inverted_pendulum",))


def test_fell_back_counts_seeds_below_the_threshold_after_reaching_it(tmp_path):
    dips = reaching_at(500)
    dips[5] = 0.0  # reached at 500, below at 1,500
    write_run(tmp_path, "inverted_pendulum", "cvae_no_adapt", 0, dips)
    write_run(tmp_path, "inverted_pendulum", "cvae_no_adapt", 1, reaching_at(500))
    runs = load_runs([str(tmp_path)])
    assert dr.fell_back(runs, "cvae_no_adapt", "inverted_pendulum") == 1


def report(runs: dict[str, list[list[int | None]]], radius: float = 0.02) -> dict:
    return {
        "radius": radius,
        "runs": {
            name: [{"env_steps": 5500 + 500 * i, "steps_to_radius": eps} for i, eps in enumerate(c)]
            for name, c in runs.items()
        },
    }


def test_claim_e_means_each_seeds_episodes_with_never_as_151():
    r = report({"cvae_mbpo/seed0": [[10, None], [20, 30]], "mbpo/seed0": [[None, None]]})
    assert dr.within_steps([r]) == {"cvae_mbpo": {0: (10 + 151 + 20 + 30) / 4}, "mbpo": {0: 151.0}}
    with pytest.raises(SystemExit, match="within 0.02 m"):
        dr.within_steps([report({"mbpo/seed0": [[1]]}, radius=0.05)])


def test_claim_e_verdict_follows_the_one_sided_test():
    sooner = {f"cvae_mbpo/seed{s}": [[20 + s, 30]] for s in range(6)}
    later = {f"mbpo/seed{s}": [[100 + s, None]] for s in range(6)}
    (c,), verdict = dr.claim_e([report(sooner), report(later)])
    assert verdict == "supported" and c.p == c.p_holm and c.p < dr.ALPHA
    same = {f"cvae_mbpo/seed{s}": [[100 + s, None]] for s in range(6)}
    _, verdict = dr.claim_e([report(same), report(later)])
    assert verdict == "not decided at this budget"


def test_the_command_writes_the_table_and_the_json(tmp_path, capsys):
    for seed in range(5):
        write_run(tmp_path / "runs", "swimmer", "cvae_mbpo", seed, reaching_at(750, "swimmer"))
        write_run(tmp_path / "runs", "swimmer", "cvae_no_adapt", seed, reaching_at(3000, "swimmer"))
    dr.main(["c", str(tmp_path / "runs"), "--tasks", "swimmer", "--out", str(tmp_path / "out")])
    assert "**Verdict by the rule:** supported." in capsys.readouterr().out
    saved = json.loads((tmp_path / "out" / "claim_c.json").read_text())
    assert saved["verdict"] == "supported" and saved["alpha"] == 0.05
    (c,) = saved["comparisons"]
    assert (c["task"], c["other"], c["n_method"], c["median_method"]) == (
        "swimmer",
        "cvae_no_adapt",
        5,
        750,
    )
    assert math.isclose(c["p"], c["p_holm"])  # one comparison
    assert saved["fell_back"] == {"cvae_mbpo/swimmer": 0, "cvae_no_adapt/swimmer": 0}
    # both end at the same return: every pair ties, which counts one half
    assert saved["probability_of_improvement"]["cvae_no_adapt"] == {
        "point": 0.5,
        "low": 0.5,
        "high": 0.5,
    }
    assert "| swimmer | `cvae_no_adapt` | 5, 5 |" in (tmp_path / "out" / "claim_c.md").read_text()


def test_probability_of_improvement_is_one_when_every_run_ends_higher(tmp_path):
    for seed in range(4):
        write_run(tmp_path, "reacher", "cvae_mbpo", seed, [-5.0 - seed] * 20)
        write_run(tmp_path, "reacher", "mbpo", seed, [-30.0 - seed] * 20)
        write_run(tmp_path, "reacher", "sac", seed, [-5.0 - seed] * 20)  # the same as cvae_mbpo
    runs = load_runs([str(tmp_path)])
    poi = dr.probability_of_improvement(runs, ("mbpo", "sac", "ddpg"), reps=200)
    assert set(poi) == {"mbpo", "sac"}  # ddpg has no runs
    assert poi["mbpo"] == {"point": 1.0, "low": 1.0, "high": 1.0}
    # by hand over the 16 pairs of final returns -5..-8 against -5..-8: 6 wins, 4 ties, 6 losses
    assert poi["sac"]["point"] == pytest.approx((6 + 4 / 2) / 16)


def test_a_baseline_with_a_shorter_budget_is_compared_at_that_budget(tmp_path):
    # cvae_mbpo reaches at 3,000 of 5,000; ddpg ran to 2,000 only and never reached: read at
    # 2,000, both sides count 2,250, a tie, not a cvae_mbpo loss
    for seed in range(6):
        write_run(tmp_path, "inverted_pendulum", "cvae_mbpo", seed, reaching_at(3000))
        write_run(
            tmp_path, "inverted_pendulum", "ddpg", seed, reaching_at(None)[:8], total_frames=2000
        )
        for other in ("mbpo", "ampo", "sac"):
            write_run(tmp_path, "inverted_pendulum", other, seed, reaching_at(3000))
    comparisons, verdict = dr.claim_a(load_runs([str(tmp_path)]), ("inverted_pendulum",))
    *same_budget, c = comparisons
    assert all(o.read_at is None for o in same_budget)
    assert c.read_at == 2000 and c.median_method == c.median_other == 2250
    assert not c.rejects and not c.reverse_rejects
    assert "`ddpg` on inverted_pendulum ran to another budget" in dr.markdown(comparisons, verdict)
