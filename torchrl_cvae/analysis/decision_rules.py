"""The decision rules of the 10-seed runs, applied to the runs' files as the claim pages state them.

    python -m torchrl_cvae.analysis.decision_rules a \
        results/paper150_inverted_pendulum_10seeds/runs results/paper150_reacher_10seeds/runs \
        results/paper150_inverted_pendulum/runs/ddpg results/paper150_reacher/runs/ddpg --out DIR
    python -m torchrl_cvae.analysis.decision_rules c RUNS... --out DIR
    python -m torchrl_cvae.analysis.decision_rules e TRAJECTORIES.json... --out DIR

Claims (a), (c) and (e) state their test before the runs (``docs/results/claim-{a,c,e}.md``,
"Decision rule for the 10-seed runs"); this module computes the verdict, so that a page quotes it
rather than writes it. Each command prints a markdown table of the comparisons and the verdict,
and with ``--out`` writes them (``claim_<x>.md``, ``claim_<x>.json``) with the command.

* **Claims (a) and (c).** The unit is the seed; its speed is the env steps of its first evaluation
  whose mean return reaches the task's threshold (:data:`THRESHOLDS`). A run that never does, or
  that stopped on an error (``status.json`` says ``failed``), counts as its budget plus one
  evaluation interval (``total_frames + eval_every``), so it ranks behind every run that did. Where
  the two sides of a comparison ran to different budgets, both are read at the shorter one
  (``read_at`` in the table). The rule reads the runs once they have all finished: a run that is
  still going (or was killed before its budget) stops the command with its folder named. Each
  comparison is a one-sided Mann-Whitney U test (:func:`scipy.stats.mannwhitneyu`,
  ``alternative="less"``, CVAE-MBPO first), with Holm's correction over the comparisons at a
  family-wise :data:`ALPHA`; the reverse tests (the other method faster) are corrected the same way.
  Claim (a) compares ``cvae_mbpo`` with ``mbpo``, ``ampo``, ``sac`` and ``ddpg`` on
  InvertedPendulum and Reacher; claim (c) compares it with ``cvae_no_adapt`` on those and
  Swimmer, and decides on Swimmer. Every comparison the rule names needs runs on both sides.
  Beside the verdict, not deciding: rliable's probability of improvement with its 95 % interval
  (:func:`probability_of_improvement`) and, for claim (c), the seeds that fall back below the
  threshold after reaching it (:func:`fell_back`).
* **Claim (e).** From the JSON files of
  :mod:`torchrl_cvae.analysis.plot_reacher_trajectories` (the kept checkpoints' evaluation
  episodes): per seed, the mean over all its episodes of the first step within 2 cm of the target,
  an episode that never gets there counting as :data:`NEVER_WITHIN`; a one-sided Mann-Whitney U
  test of the per-seed means (``cvae_mbpo`` first against ``mbpo``) at :data:`ALPHA`.

With ``--interim --tasks <a part of the rule's tasks>`` (claims (a) and (c)) it gives no verdict:
:mod:`torchrl_cvae.analysis.interim_rules` says what the comparisons that have run already settle
in the rule's Holm family, whatever the others give.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from omegaconf import OmegaConf
from scipy import stats

from torchrl_cvae.analysis.aggregate import (
    DEFAULT_THRESHOLDS,
    normalized_scores,
    seeded_numpy,
)
from torchrl_cvae.pipeline.run_dir import read_status

__all__ = [
    "ALPHA",
    "NEVER_WITHIN",
    "THRESHOLDS",
    "Comparison",
    "claim_a",
    "claim_c",
    "claim_e",
    "fell_back",
    "holm",
    "main",
    "probability_of_improvement",
    "ranked_steps",
    "speed_comparisons",
    "steps_to_threshold",
    "within_steps",
]

#: The family-wise level of every rule.
ALPHA = 0.05
#: The returns the rules count as reached (claim (a)'s page: 140 on InvertedPendulum, −15 on
#: Reacher; claim (c)'s: 30 on Swimmer).
THRESHOLDS = {**DEFAULT_THRESHOLDS, "reacher": -15.0, "swimmer": 30.0}
#: Claim (e)'s count for an episode that never comes within 2 cm: one past the 150-step episode.
NEVER_WITHIN = 151
#: Claim (e)'s radius, in metres.
RADIUS = 0.02
#: Claim (a)'s baselines and tasks, and claim (c)'s tasks, as the rules name them.
CLAIM_A_BASELINES = ("mbpo", "ampo", "sac", "ddpg")
CLAIM_A_TASKS = ("inverted_pendulum", "reacher")
CLAIM_C_TASKS = ("inverted_pendulum", "reacher", "swimmer")
METHOD = "cvae_mbpo"


@dataclass
class Comparison:
    """One one-sided test of a rule: ``method`` against ``other`` on ``task``."""

    task: str
    method: str
    other: str
    n_method: int
    n_other: int
    median_method: float
    median_other: float
    p: float  # one-sided: the method lower (faster, or sooner within 2 cm)
    p_reverse: float  # one-sided: the other lower
    p_holm: float = math.nan
    p_reverse_holm: float = math.nan
    read_at: int | None = None  # the shorter budget, where the two sides ran to different ones

    @property
    def rejects(self) -> bool:
        return self.p_holm <= ALPHA

    @property
    def reverse_rejects(self) -> bool:
        return self.p_reverse_holm <= ALPHA


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the order given: the i-th smallest p times
    (m - i), made non-decreasing, capped at 1; an adjusted p at most α rejects at family-wise α.

    Examples:
        >>> [round(p, 3) for p in holm([0.01, 0.04, 0.03])]
        [0.03, 0.06, 0.06]
    """
    m = len(pvalues)
    order = sorted(range(m), key=lambda i: pvalues[i])
    adjusted, running = [0.0] * m, 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * pvalues[i]))
        adjusted[i] = running
    return adjusted


def steps_to_threshold(runs: pd.DataFrame, threshold: float) -> pd.DataFrame:
    """Per (algorithm, seed) of ``runs`` (:func:`~torchrl_cvae.analysis.aggregate.load_runs`,
    one task): ``steps``, the env steps of the first evaluation with a return of at least
    ``threshold`` (``inf`` for a run that never reached it or that failed), and the run's
    ``budget`` (``total_frames``) and ``eval_every``. A run that has not finished is an error: the
    rule is applied to finished runs only."""
    rows, unfinished = {}, []
    for (algorithm, seed), run in runs.groupby(["algorithm", "seed"]):
        run_dir = run.run_dir.iloc[0]
        cfg = OmegaConf.load(os.path.join(run_dir, "config.yaml"))
        status = read_status(os.path.join(run_dir, "status.json")) or {}
        state = status.get("state")
        if state not in ("finished", "failed"):
            unfinished.append(f"{run_dir} ({state or 'no status.json'})")
            continue
        hit = run[run["return"] >= threshold].env_steps
        steps = math.inf if state == "failed" or hit.empty else float(hit.min())
        rows[(algorithm, int(seed))] = (steps, cfg.total_frames, cfg.eval_every)
    if unfinished:
        raise SystemExit(
            "the rule reads finished runs only; not finished: " + ", ".join(sorted(unfinished))
        )
    table = pd.DataFrame.from_dict(rows, orient="index", columns=["steps", "budget", "eval_every"])
    table.index = pd.MultiIndex.from_tuples(table.index, names=["algorithm", "seed"])
    return table


def ranked_steps(table: pd.DataFrame, budget: int) -> np.ndarray:
    """The rule's value of each run of ``table`` (:func:`steps_to_threshold`) read at ``budget``:
    its steps to threshold, or ``budget + eval_every`` if it did not reach the threshold by then,
    so that it ranks behind every run that did."""
    never = budget + table.eval_every.to_numpy()
    steps = table.steps.to_numpy()
    return np.where(steps <= budget, steps, never)


def _test(task: str, x: np.ndarray, y: np.ndarray, other: str, **fields) -> Comparison:
    # One-sided both ways: cvae_mbpo's values lower, and the other's.
    return Comparison(
        task=task,
        method=METHOD,
        other=other,
        n_method=len(x),
        n_other=len(y),
        median_method=float(np.median(x)),
        median_other=float(np.median(y)),
        p=float(stats.mannwhitneyu(x, y, alternative="less").pvalue),
        p_reverse=float(stats.mannwhitneyu(y, x, alternative="less").pvalue),
        **fields,
    )


def _compare(task: str, method: pd.DataFrame, other: pd.DataFrame, name: str) -> Comparison:
    # Both sides read at the shorter budget, where they differ (DDPG's older, shorter runs):
    # otherwise a short run that never got there would rank ahead of a long one that got there
    # late.
    budgets = {*method.budget, *other.budget}
    budget = min(budgets)
    read_at = int(budget) if len(budgets) > 1 else None
    x, y = ranked_steps(method, budget), ranked_steps(other, budget)
    return _test(task, x, y, name, read_at=read_at)


def _corrected(comparisons: list[Comparison]) -> list[Comparison]:
    for c, p, r in zip(
        comparisons,
        holm([c.p for c in comparisons]),
        holm([c.p_reverse for c in comparisons]),
    ):
        c.p_holm, c.p_reverse_holm = p, r
    return comparisons


def speed_comparisons(
    runs: pd.DataFrame, others: Sequence[str], tasks: Sequence[str]
) -> list[Comparison]:
    """The one-sided tests of ``cvae_mbpo`` against each of ``others`` on each of ``tasks``,
    Holm-corrected over them (the rules of claims (a) and (c), and their interim readings)."""
    # Every comparison the rule names must have runs on both sides: a rule applied to fewer
    # comparisons would be another rule (its Holm correction too).
    have = {(t, a) for t, a in runs[["task", "algorithm"]].drop_duplicates().itertuples(False)}
    missing = [f"{a} on {t}" for t in tasks for a in (METHOD, *others) if (t, a) not in have]
    if missing:
        raise SystemExit("the rule compares runs that are not given: " + ", ".join(missing))
    comparisons = []
    for task in tasks:
        if task not in THRESHOLDS:
            raise SystemExit(f"no threshold for task {task!r}; the rules have {sorted(THRESHOLDS)}")
        steps = steps_to_threshold(runs[runs.task == task], THRESHOLDS[task])
        for other in others:
            comparisons.append(_compare(task, steps.loc[METHOD], steps.loc[other], other))
    return _corrected(comparisons)


def claim_a(
    runs: pd.DataFrame, tasks: Sequence[str] = CLAIM_A_TASKS
) -> tuple[list[Comparison], str]:
    """Claim (a)'s comparisons (``cvae_mbpo`` against each of :data:`CLAIM_A_BASELINES` on each
    of ``tasks``) and verdict: *supported* if every comparison rejects,
    *contradicted* against the baselines whose reverse test rejects, otherwise *not decided at
    this budget* (with the comparisons that did and did not reject)."""
    comparisons = speed_comparisons(runs, CLAIM_A_BASELINES, tasks)
    faster = [f"{c.other} on {c.task}" for c in comparisons if c.rejects]
    slower = [f"{c.other} on {c.task}" for c in comparisons if c.reverse_rejects]
    if comparisons and len(faster) == len(comparisons):
        return comparisons, "supported"
    if slower:
        return comparisons, "contradicted against " + ", ".join(slower)
    return comparisons, (
        "not decided at this budget; rejected: "
        + (", ".join(faster) or "none")
        + "; not rejected: "
        + (", ".join(f"{c.other} on {c.task}" for c in comparisons if not c.rejects) or "none")
    )


def claim_c(
    runs: pd.DataFrame, tasks: Sequence[str] = CLAIM_C_TASKS
) -> tuple[list[Comparison], str]:
    """Claim (c)'s comparisons (``cvae_no_adapt`` on each of ``tasks``) and verdict: *supported*
    if the Swimmer comparison rejects and no task's reverse test does, *contradicted* if
    Swimmer's reverse test rejects, otherwise *not decided at this budget*."""
    if "swimmer" not in tasks:
        raise SystemExit("claim (c) is decided on Swimmer: its tasks must include it")
    comparisons = speed_comparisons(runs, ("cvae_no_adapt",), tasks)
    swimmer = [c for c in comparisons if c.task == "swimmer"]
    if swimmer[0].reverse_rejects:
        return comparisons, "contradicted"
    if swimmer[0].rejects and not any(c.reverse_rejects for c in comparisons):
        return comparisons, "supported"
    return comparisons, "not decided at this budget"


def fell_back(runs: pd.DataFrame, algorithm: str, task: str) -> int:
    """How many seeds of ``algorithm`` on ``task`` return below the threshold at an evaluation
    after the first that reached it (claim (c)'s "reported beside")."""
    count, level = 0, THRESHOLDS[task]
    of = runs[(runs.task == task) & (runs.algorithm == algorithm)]
    for _, run in of.groupby("seed"):
        reached = run[run["return"] >= level].env_steps
        if len(reached) and (run[run.env_steps > reached.min()]["return"] < level).any():
            count += 1
    return count


def probability_of_improvement(
    runs: pd.DataFrame, others: Sequence[str], reps: int = 20_000, seed: int = 0
) -> dict[str, dict[str, float]]:
    """rliable's probability that a ``cvae_mbpo`` run beats a run of each of ``others``, over
    the tasks both ran, on the min-max normalised returns at the end
    (:func:`~torchrl_cvae.analysis.aggregate.normalized_scores` over ``cvae_mbpo`` and
    ``others``), with its 95 % stratified-bootstrap interval: reported beside the rule, not
    deciding (the normalisation moves with the set of runs)."""
    from rliable import library as rly
    from rliable import metrics

    runs = runs[runs.algorithm.isin([METHOD, *others])]
    scores, _, _ = normalized_scores(runs, 1.0)
    pairs = {o: [scores[METHOD], scores[o]] for o in others if o in scores}
    with seeded_numpy(seed):
        point, interval = rly.get_interval_estimates(
            pairs,
            metrics.probability_of_improvement,
            reps=reps,
            random_state=np.random.RandomState(seed),
        )
    out = {}
    for o in pairs:
        low, high = np.asarray(interval[o], dtype=float).reshape(2)
        out[o] = {
            "point": float(np.asarray(point[o]).item()),
            "low": float(low),
            "high": float(high),
        }
    return out


def within_steps(trajectories: Sequence[dict]) -> dict[str, dict[int, float]]:
    """Per algorithm and seed, claim (e)'s metric from the reports of
    :mod:`~torchrl_cvae.analysis.plot_reacher_trajectories`: the mean over the episodes of every
    kept checkpoint of the first step within 2 cm, :data:`NEVER_WITHIN` for an episode that never
    gets there."""
    out: dict[str, dict[int, float]] = {}
    for report in trajectories:
        if not math.isclose(report["radius"], RADIUS):
            raise SystemExit(
                f"claim (e) counts steps within {RADIUS} m; a report has {report['radius']}"
            )
        for name, checkpoints in report["runs"].items():
            algorithm, seed = name.rsplit("/seed", 1)
            steps = [
                NEVER_WITHIN if s is None else s for c in checkpoints for s in c["steps_to_radius"]
            ]
            if int(seed) in out.get(algorithm, {}):
                raise SystemExit(f"{name} is in more than one report")
            out.setdefault(algorithm, {})[int(seed)] = float(np.mean(steps))
    return out


def claim_e(trajectories: Sequence[dict]) -> tuple[list[Comparison], str]:
    """Claim (e)'s comparison (``cvae_mbpo`` against ``mbpo``, per-seed means) and verdict."""
    per_seed = within_steps(trajectories)
    missing = {METHOD, "mbpo"} - set(per_seed)
    if missing:
        raise SystemExit(f"claim (e) compares {METHOD} with mbpo; no runs of {sorted(missing)}")
    c = _test(
        "reacher",
        np.array(list(per_seed[METHOD].values())),
        np.array(list(per_seed["mbpo"].values())),
        "mbpo",
    )
    c.p_holm, c.p_reverse_holm = c.p, c.p_reverse  # one comparison: nothing to correct
    verdict = "supported" if c.rejects else "contradicted" if c.reverse_rejects else None
    return [c], verdict or "not decided at this budget"


def markdown(comparisons: Sequence[Comparison], verdict: str) -> str:
    """The comparisons as a markdown table, and the verdict under it."""
    lines = [
        (
            "| task | against | seeds | median, cvae_mbpo | median, other | p | p (Holm) | "
            "reverse p (Holm) | rejects |"
        ),
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in comparisons:
        lines.append(
            f"| {c.task} | `{c.other}` | {c.n_method}, {c.n_other} | {c.median_method:,.1f} | "
            f"{c.median_other:,.1f} | {c.p:.4f} | {c.p_holm:.4f} | {c.p_reverse_holm:.4f} | "
            f"{'yes' if c.rejects else 'no'} |"
        )
    notes = [
        f"`{c.other}` on {c.task} ran to another budget than `{METHOD}`: both are read at "
        f"{c.read_at:,} env steps."
        for c in comparisons
        if c.read_at is not None
    ]
    if notes:
        lines += ["", *(f"- {note}" for note in notes)]
    return "\n".join(lines) + f"\n\n**Verdict by the rule:** {verdict}.\n"


def main(argv: list[str] | None = None) -> None:
    """The command line (``torchrl-cvae-decide``); see :mod:`torchrl_cvae.analysis.decide`."""
    from torchrl_cvae.analysis.decide import main as decide

    decide(argv)


if __name__ == "__main__":
    main()
