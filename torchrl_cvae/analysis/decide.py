"""The command line of the decision rules: ``torchrl-cvae-decide a|b|c|e PATHS... [--out DIR]``.

:mod:`torchrl_cvae.analysis.decision_rules` has the rules of claims (a), (c) and (e), and says
what they compute; :mod:`torchrl_cvae.analysis.claim_b` has claim (b)'s;
``--interim`` reads a part of a rule's tasks through :mod:`torchrl_cvae.analysis.interim_rules`.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from dataclasses import asdict

import pandas as pd

from torchrl_cvae.analysis import claim_b as rule_b
from torchrl_cvae.analysis.aggregate import load_runs
from torchrl_cvae.analysis.decision_rules import (
    ALPHA,
    CLAIM_A_BASELINES,
    CLAIM_A_TASKS,
    CLAIM_C_TASKS,
    METHOD,
    claim_a,
    claim_c,
    claim_e,
    fell_back,
    markdown,
    probability_of_improvement,
    within_steps,
)
from torchrl_cvae.analysis.figure_files import command_of
from torchrl_cvae.analysis.interim_rules import FAMILY, interim, interim_markdown

__all__ = ["main"]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description="The decision rules of the 10-seed runs, applied to the runs' files as the "
        "claim pages state them."
    )
    parser.add_argument("claim", choices=("a", "b", "c", "e"))
    parser.add_argument(
        "paths", nargs="+", help="run folders (a, b, c) or trajectory JSON files (e)"
    )
    parser.add_argument("--out", default=None, help="folder for claim_<x>.md and .json")
    parser.add_argument(
        "--tasks", nargs="+", default=None, help="(a, c) other tasks than the rule's: another rule"
    )
    parser.add_argument(
        "--interim",
        action="store_true",
        help="(a, c) with --tasks a part of the rule's: what they settle, no verdict",
    )
    args = parser.parse_args(argv)
    if args.interim:
        return _interim_main(args, argv)
    if args.claim == "b":
        return _claim_b_main(args, argv)
    if args.claim == "e":
        reports = []
        for path in args.paths:
            with open(path) as f:
                reports.append(json.load(f))
        comparisons, verdict = claim_e(reports)
        beside: dict = {"per_seed_mean_step_within": within_steps(reports)}
    else:
        runs = load_runs(args.paths)
        rule, tasks = (claim_a, CLAIM_A_TASKS) if args.claim == "a" else (claim_c, CLAIM_C_TASKS)
        tasks = tuple(args.tasks or tasks)
        comparisons, verdict = rule(runs, tasks)
        beside = _beside(runs, args.claim, tasks)
    text = markdown(comparisons, verdict)
    print(text, end="")
    for key, value in beside.items():
        print(f"{key}: {value}")
    if args.out:
        record = {"verdict": verdict, "comparisons": [asdict(c) for c in comparisons], **beside}
        _write(args.out, f"claim_{args.claim}", argv, text, record)


def _beside(runs: pd.DataFrame, claim: str, tasks: Sequence[str]) -> dict:
    # What claims (a) and (c) report beside the rule, not deciding, on the rule's tasks only.
    runs = runs[runs.task.isin(tasks)]
    others = CLAIM_A_BASELINES if claim == "a" else ("cvae_no_adapt",)
    beside = {"probability_of_improvement": probability_of_improvement(runs, others)}
    if claim == "c":
        beside["fell_back"] = {
            f"{a}/{t}": fell_back(runs, a, t)
            for t in sorted(runs.task.unique())
            for a in (METHOD, "cvae_no_adapt")
        }
    return beside


def _claim_b_main(args: argparse.Namespace, argv: list[str] | None) -> None:
    comparisons, verdict, values = rule_b.claim_b(load_runs(args.paths))
    text = rule_b.markdown(comparisons, verdict)
    print(text, end="")
    if args.out:
        record = {
            "verdict": verdict,
            "end_evaluations": rule_b.END_EVALUATIONS,
            "comparisons": [asdict(c) for c in comparisons],
            "end_returns": values,
        }
        _write(args.out, "claim_b", argv, text, record)


def _write(out: str, stem: str, argv: list[str] | None, text: str, record: dict) -> None:
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, stem)
    with open(f"{path}.md", "w") as f:
        f.write(f"```bash\n{command_of(argv)}\n```\n\n{text}")
    with open(f"{path}.json", "w") as f:
        json.dump({"command": command_of(argv), "alpha": ALPHA, **record}, f, indent=1)


def _interim_main(args: argparse.Namespace, argv: list[str] | None) -> None:
    if args.claim in ("b", "e") or not args.tasks:
        raise SystemExit("--interim reads claims a and c on the tasks given with --tasks")
    runs = load_runs(args.paths)
    comparisons, notes = interim(runs, args.claim, args.tasks)
    beside = _beside(runs, args.claim, args.tasks)
    text = interim_markdown(comparisons, notes, FAMILY[args.claim])
    print(text, end="")
    for key, value in beside.items():
        print(f"{key}: {value}")
    if args.out:
        record = {"family": FAMILY[args.claim], "notes": notes, **beside}
        holm_free = ("p_holm", "p_reverse_holm")  # NaN here: no Holm over a part of a family
        record["comparisons"] = [
            {k: v for k, v in asdict(c).items() if k not in holm_free} for c in comparisons
        ]
        _write(args.out, f"claim_{args.claim}_interim", argv, text, record)


if __name__ == "__main__":
    main()
