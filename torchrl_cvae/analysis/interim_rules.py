"""What the finished part of a decision rule already settles, while the rest of its runs are to come.

Claims (a) and (c) correct their one-sided tests with Holm's method over a family the rule fixes
(8 comparisons for claim (a), 3 for claim (c); :data:`FAMILY`). Before every task of the rule has
run, no verdict can be given, but Holm's adjusted p of a comparison is bounded whatever the others
give: it is at least its raw p and at most ``m`` times it. So a comparison whose raw p exceeds
:data:`~torchrl_cvae.analysis.decision_rules.ALPHA` cannot reject by the rule, and one whose raw p
is at most ``ALPHA / m`` rejects by it, whatever the comparisons still to run give; between the two
it is *open*. :func:`interim` classifies the comparisons of the tasks given so, both ways, and says
which verdicts they already rule out::

    torchrl-cvae-decide a results/paper150_inverted_pendulum_10seeds/runs \\
        results/paper150_inverted_pendulum/runs/ddpg --tasks inverted_pendulum --interim

The tables it writes carry no verdict and no Holm column, so that they cannot be read as the rule's.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from torchrl_cvae.analysis import decision_rules as rules

__all__ = ["FAMILY", "interim", "interim_markdown", "settles"]

#: The size of each rule's Holm family: claim (a)'s baselines times its tasks, claim (c)'s tasks.
FAMILY = {
    "a": len(rules.CLAIM_A_BASELINES) * len(rules.CLAIM_A_TASKS),
    "c": len(rules.CLAIM_C_TASKS),
}
_RULE_TASKS = {"a": rules.CLAIM_A_TASKS, "c": rules.CLAIM_C_TASKS}
_OTHERS = {"a": rules.CLAIM_A_BASELINES, "c": ("cvae_no_adapt",)}


def settles(p: float, m: int, alpha: float = rules.ALPHA) -> str:
    """What a raw one-sided ``p`` settles in a Holm family of ``m`` at family-wise ``alpha``,
    whatever the other ``m - 1`` p-values are: ``"rejects"`` (``p <= alpha / m``),
    ``"cannot reject"`` (``p > alpha``) or ``"open"``.

    Examples:
        >>> [settles(p, 8) for p in (0.005, 0.03, 0.2)]
        ['rejects', 'open', 'cannot reject']
    """
    if p <= alpha / m:
        return "rejects"
    return "cannot reject" if p > alpha else "open"


def interim(
    runs: pd.DataFrame, claim: str, tasks: Sequence[str]
) -> tuple[list[rules.Comparison], list[str]]:
    """The comparisons of claim ``claim`` (``"a"`` or ``"c"``) on ``tasks``, a part of the rule's
    tasks, without Holm's correction (``p_holm`` and ``p_reverse_holm`` are NaN), and the
    sentences that say what they settle in the rule's family of :data:`FAMILY`."""
    if claim not in FAMILY:
        raise SystemExit(f"an interim reading is for claims {sorted(FAMILY)}, not {claim!r}")
    outside = sorted(set(tasks) - set(_RULE_TASKS[claim]))
    if outside:
        raise SystemExit(
            f"claim ({claim})'s rule has tasks {list(_RULE_TASKS[claim])}; not {outside}"
        )
    pending = [t for t in _RULE_TASKS[claim] if t not in tasks]
    if not pending:
        raise SystemExit(f"every task of claim ({claim})'s rule is given: apply the rule itself")
    comparisons = rules.speed_comparisons(runs, _OTHERS[claim], tasks)
    for c in comparisons:  # Holm over a part of the family is no reading of the rule
        c.p_holm = c.p_reverse_holm = float("nan")
    m = FAMILY[claim]
    never = [f"{c.other} on {c.task}" for c in comparisons if settles(c.p, m) == "cannot reject"]
    reverse = [
        f"{c.other} on {c.task}" for c in comparisons if settles(c.p_reverse, m) == "rejects"
    ]
    notes = [f"No verdict: the rule's comparisons on {', '.join(pending)} are still to run."]
    notes += [
        f"`{c.other}` on {c.task} ran to another budget than `{rules.METHOD}`: both are read at "
        f"{c.read_at:,} env steps."
        for c in comparisons
        if c.read_at is not None
    ]
    if claim == "a" and never:
        notes.append(f"*Supported* is ruled out: {', '.join(never)} cannot reject.")
    if claim == "c" and "swimmer" in pending:
        notes.append("The rule decides on Swimmer, whose runs are to come.")
    if reverse:  # the other faster, whatever the rest give
        notes.append(
            f"*Contradicted* against {', '.join(reverse)}, whatever the rest give."
            if claim == "a"
            else f"*Supported* is ruled out: the reverse test rejects on {', '.join(reverse)}."
        )
    return comparisons, notes


def interim_markdown(comparisons: Sequence[rules.Comparison], notes: Sequence[str], m: int) -> str:
    """The interim comparisons as a markdown table (raw p both ways, and what each settles in a
    family of ``m``), and the notes under it."""
    lines = [
        (
            "| task | against | seeds | median, cvae_mbpo | median, other | p | settles | "
            "reverse p | reverse settles |"
        ),
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in comparisons:
        lines.append(
            f"| {c.task} | `{c.other}` | {c.n_method}, {c.n_other} | {c.median_method:,.1f} | "
            f"{c.median_other:,.1f} | {c.p:.4f} | {settles(c.p, m)} | {c.p_reverse:.4f} | "
            f"{settles(c.p_reverse, m)} |"
        )
    lines.append(
        f"\nSettles: in the rule's Holm family of {m} at α = {rules.ALPHA}, whatever the "
        f"comparisons still to run give (rejects: p ≤ α/{m}; cannot reject: p > α)."
    )
    return "\n".join(lines) + "\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"
