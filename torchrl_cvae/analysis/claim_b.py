"""Claim (b)'s decision rule, applied to the runs' files as its experiment's page states it.

    torchrl-cvae-decide b results/paper150_hopper_bf16/runs \
        results/paper150_bf16/runs/hopper/sac --out results/paper150_hopper_bf16/decisions

The paper's claim (b): on Hopper, the CVAE's return at convergence is lower than the model-free
method's. The rule (``results/paper150_hopper_bf16/README.md``, stated before the runs):

* **The metric of a seed**: its return at the end of the budget, the mean of its last
  :data:`END_EVALUATIONS` evaluation returns up to the budget (``total_frames``), so that one
  evaluation's noise does not decide.
* **The test**: a one-sided Mann-Whitney U test (:func:`scipy.stats.mannwhitneyu`), ``cvae_mbpo``
  lower than ``sac``, at :data:`~torchrl_cvae.analysis.decision_rules.ALPHA`. *supported* if it
  rejects, *contradicted* if the reverse test (``sac`` lower) rejects, *not decided at this
  budget* otherwise.
* **Beside it, not deciding**: the same test of ``mbpo`` against ``sac`` and of ``cvae_mbpo``
  against ``mbpo``.

Only finished runs are read: a run still going stops the command with its folder named.
"""

from __future__ import annotations

import os

import numpy as np
import pandas as pd
from scipy import stats

from torchrl_cvae.analysis.decision_rules import ALPHA, Comparison, steps_to_threshold
from torchrl_cvae.pipeline.run_dir import read_status

__all__ = ["END_EVALUATIONS", "PAIRS", "claim_b", "end_returns", "markdown"]

#: How many of a run's last evaluations its end return averages: 28,250 to 30,000 env steps.
END_EVALUATIONS = 8
#: The rule's comparison first, then those reported beside it: (method, other).
PAIRS = (("cvae_mbpo", "sac"), ("mbpo", "sac"), ("cvae_mbpo", "mbpo"))


def end_returns(runs: pd.DataFrame) -> dict[str, dict[int, float]]:
    """Algorithm -> seed -> the mean of the run's last :data:`END_EVALUATIONS` evaluation returns
    up to its budget. A run that has not finished, or that failed, is an error."""
    table = steps_to_threshold(runs, np.inf)  # raises on a run that has not finished
    out: dict[str, dict[int, float]] = {}
    for (algorithm, seed), run in runs.groupby(["algorithm", "seed"]):
        run_dir = run.run_dir.iloc[0]
        if (read_status(os.path.join(run_dir, "status.json")) or {}).get("state") == "failed":
            raise SystemExit(f"{run_dir} failed: the rule has no end return for it")
        budget = int(table.loc[(algorithm, seed), "budget"])
        evaluations = run[run.env_steps <= budget].sort_values("env_steps")["return"]
        if len(evaluations) < END_EVALUATIONS:
            raise SystemExit(
                f"{run_dir}: {len(evaluations)} evaluations, the rule averages the "
                f"last {END_EVALUATIONS}"
            )
        out.setdefault(algorithm, {})[int(seed)] = float(evaluations.iloc[-END_EVALUATIONS:].mean())
    return out


def _compare(values: dict[str, dict[int, float]], method: str, other: str) -> Comparison:
    x, y = (np.array(list(values[name].values())) for name in (method, other))
    p = float(stats.mannwhitneyu(x, y, alternative="less").pvalue)
    p_reverse = float(stats.mannwhitneyu(y, x, alternative="less").pvalue)
    return Comparison(
        task="hopper", method=method, other=other, n_method=len(x), n_other=len(y),
        median_method=float(np.median(x)), median_other=float(np.median(y)),
        p=p, p_reverse=p_reverse, p_holm=p, p_reverse_holm=p_reverse,  # one test decides
    )


def claim_b(runs: pd.DataFrame) -> tuple[list[Comparison], str, dict]:
    """The rule's comparison and those beside it (:data:`PAIRS`), the verdict, and each seed's end
    return. ``runs``: :func:`load_runs` of Hopper runs of ``cvae_mbpo``, ``sac`` and ``mbpo``."""
    tasks = set(runs.task)
    if tasks != {"hopper"}:
        raise SystemExit(f"claim (b) is decided on Hopper; these runs are of {sorted(tasks)}")
    values = end_returns(runs)
    missing = {"cvae_mbpo", "sac"} - set(values)
    if missing:
        raise SystemExit(f"claim (b) compares cvae_mbpo with sac; no runs of {sorted(missing)}")
    comparisons = [_compare(values, m, o) for m, o in PAIRS if {m, o} <= set(values)]
    rule = comparisons[0]
    verdict = (
        "supported" if rule.p <= ALPHA
        else "contradicted" if rule.p_reverse <= ALPHA
        else "not decided at this budget"
    )
    return comparisons, verdict, values


def markdown(comparisons: list[Comparison], verdict: str) -> str:
    """The comparisons as a table (the first decides), and the verdict."""
    lines = [
        "| method | against | seeds | median end return, method | median, other | p (method "
        "lower) | reverse p | decides |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for i, c in enumerate(comparisons):
        lines.append(
            f"| `{c.method}` | `{c.other}` | {c.n_method}, {c.n_other} | {c.median_method:.1f} | "
            f"{c.median_other:.1f} | {c.p:.4f} | {c.p_reverse:.4f} | {'yes' if i == 0 else 'no'} |"
        )
    return "\n".join(lines) + f"\n\n**Verdict by the rule:** {verdict}.\n"
