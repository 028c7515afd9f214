"""The results pages' numbers against the committed files (torchrl_cvae.analysis.results_numbers).

The first test is the check itself on the repository: a page whose number no longer follows from
the runs, or a new number in a results table, verdict or bullet that nobody declared, fails it.
The others run the check on small synthetic pages and files.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from torchrl_cvae.analysis import results_numbers as rn
from torchrl_cvae.analysis.results_numbers import cli

ROOT = Path(__file__).resolve().parents[2]


def test_the_results_pages_match_the_committed_files():
    declared, scopes = rn.declarations()
    problems = rn.check(declared, scopes, rn.Files(ROOT))
    assert not problems, "\n".join(map(str, problems))


def test_the_declarations_cover_the_claim_pages():
    declared, scopes = rn.declarations()
    pages = {item.page for item in declared}
    for page in ("claim-a", "claim-c", "claim-d", "claim-e", "index"):
        assert f"docs/results/{page}.md" in pages
    assert {"docs/beyond-the-paper.md", "README.md"} <= pages
    assert {scope.page for scope in scopes} >= pages


# ---------------------------------------------------------------------------------------------
# Synthetic pages and files

PAGE = """# A claim

**Verdict.** *Not decided.* Over 2 seeds the method scores 1.5 on average.

| algorithm | mean | range |
| --- | --- | --- |
| `a` | 1.5 | 1.0 to 2.0 |
| `b` | −0.5 | −1.0 to 0.0 |

- **The method is ahead**: 1.5 against −0.5 (seed 0 and seed 1 of `results/x_2`, Fig. 3).

```bash
python make.py --steps 5000   # numbers in code blocks are out of scope
```

A plain paragraph with 12 numbers is out of scope too.
"""


def _files(tmp_path: Path) -> rn.Files:
    (tmp_path / "page.md").write_text(PAGE)
    pd.DataFrame(
        {"algorithm": ["a", "a", "b", "b"], "seed": [0, 1, 0, 1], "ret": [1.0, 2.0, -1.0, 0.0]}
    ).to_csv(tmp_path / "returns.csv", index=False)
    return rn.Files(tmp_path)


def _stats(f: rn.Files, algorithm: str) -> pd.Series:
    table = f.csv("returns.csv")
    return table[table.algorithm == algorithm].ret


def _declared(page: str = "page.md"):
    return [
        rn.Quote(
            page,
            "Over 2 seeds the method scores 1.5 on average.",
            lambda f: [
                rn.integer(f.csv("returns.csv").seed.nunique()),
                rn.f1(_stats(f, "a").mean()),
            ],
        ),
        rn.Table(
            page,
            "| algorithm | mean | range |",
            lambda f: {
                a: [
                    rn.f1(_stats(f, a).mean()),
                    f"{rn.f1(_stats(f, a).min())} to {rn.f1(_stats(f, a).max())}",
                ]
                for a in ("a", "b")
            },
        ),
        rn.Quote(
            page,
            "1.5 against −0.5",
            lambda f: [rn.f1(_stats(f, a).mean()) for a in ("a", "b")],
            holds=lambda f: _stats(f, "a").mean() > _stats(f, "b").mean(),
        ),
    ]


def test_a_correct_page_passes(tmp_path):
    files = _files(tmp_path)
    assert rn.check(_declared(), [rn.Scope("page.md")], files) == []


def test_a_wrong_number_is_caught(tmp_path):
    files = _files(tmp_path)
    (tmp_path / "page.md").write_text(PAGE.replace("| `b` | −0.5 |", "| `b` | −0.4 |"))
    problems = rn.check(_declared(), [rn.Scope("page.md")], files)
    assert [(p.quoted, p.recomputed) for p in problems] == [("−0.4", "−0.5")]
    assert "row 'b'" in problems[0].where


def test_a_wrong_number_in_a_quote_is_caught_as_a_mismatch(tmp_path):
    files = _files(tmp_path)
    (tmp_path / "page.md").write_text(PAGE.replace("scores 1.5 on", "scores 1.6 on"))
    problems = rn.check(_declared(), [rn.Scope("page.md")], files)
    assert [(p.page, p.quoted, p.recomputed) for p in problems] == [("page.md", "1.6", "1.5")]


def test_a_changed_file_is_caught(tmp_path):
    files = _files(tmp_path)
    pd.DataFrame(
        {"algorithm": ["a", "a", "b", "b"], "seed": [0, 1, 0, 1], "ret": [1.0, 2.2, -1.0, 0.0]}
    ).to_csv(tmp_path / "returns.csv", index=False)
    problems = rn.check(_declared(), [rn.Scope("page.md")], files)
    assert sorted((p.quoted, p.recomputed) for p in problems) == [
        ("1.5", "1.6"),
        ("1.5", "1.6"),
        ("1.5", "1.6"),
        ("2.0", "2.2"),
    ]


def test_a_statement_that_no_longer_holds_is_caught(tmp_path):
    files = _files(tmp_path)
    declared = _declared()
    declared[2] = rn.Quote(
        "page.md",
        "1.5 against −0.5",
        declared[2].values,
        holds=lambda f: _stats(f, "a").mean() < _stats(f, "b").mean(),
    )
    problems = rn.check(declared, [rn.Scope("page.md")], files)
    assert [p.recomputed for p in problems] == ["does not hold in the files"]


def test_an_undeclared_number_is_flagged(tmp_path):
    files = _files(tmp_path)
    page = PAGE + "\n- A new finding: 3.14 of the runs.\n"
    (tmp_path / "page.md").write_text(page)
    problems = rn.check(_declared(), [rn.Scope("page.md")], files)
    assert len(problems) == 1
    assert "undeclared numbers in a bullets item" in problems[0].where
    assert problems[0].recomputed == "not declared: 3.14"


def test_an_undeclared_table_and_verdict_are_flagged(tmp_path):
    files = _files(tmp_path)
    problems = rn.check(_declared()[2:], [rn.Scope("page.md")], files)
    wheres = sorted(p.where.split(" under")[0] for p in problems)
    assert wheres == ["undeclared numbers in a verdict item", "undeclared table"]


def test_unchecked_spans_and_given_numbers_are_declared_not_recomputed(tmp_path):
    files = _files(tmp_path)
    page = PAGE + "\n- The machine was about 2.2× slower (k = 10).\n"
    (tmp_path / "page.md").write_text(page)
    declared = [
        *_declared(),
        rn.Unchecked("page.md", "about 2.2× slower", "an estimate from the record"),
        rn.Quote("page.md", "(k = 10)", lambda f: [rn.GIVEN], why="a setting"),
    ]
    assert rn.check(declared, [rn.Scope("page.md")], files) == []


def test_a_quote_that_left_the_page_and_a_missing_file_are_reported(tmp_path):
    files = _files(tmp_path)
    declared = [
        rn.Quote("page.md", "a sentence that is not there: 4.0", lambda f: ["4.0"]),
        rn.Quote("page.md", "1.5 against −0.5", lambda f: [f.csv("missing.csv")]),
    ]
    problems = rn.check(declared, [], files)
    assert problems[0].recomputed == "not in the page"
    assert problems[1].recomputed.startswith("cannot recompute: FileNotFoundError")


def test_a_quote_that_lists_too_few_values_is_reported(tmp_path):
    files = _files(tmp_path)
    declared = [rn.Quote("page.md", "1.5 against −0.5", lambda f: ["1.5"])]
    (problem,) = rn.check(declared, [], files)
    assert problem.recomputed.startswith("1 values")


@pytest.mark.parametrize(
    "text, expected",
    [
        ("3,550 against 3,350 env steps", ["3,550", "3,350"]),
        ("−13.7 (−16.6 to −11.6)", ["−13.7", "−16.6", "−11.6"]),
        ("0.84 [0.73, 0.90]", ["0.84", "0.73", "0.90"]),
        ("0.23–0.33× and 85–92 %", ["0.23", "0.33", "85", "92"]),
        ("seed 4: −24.9, seeds 0–4, Fig. 11b, eq. 10, §2, 1σ", ["−24.9"]),
        ("`results/paper150_reacher` [claim (a)](claim-a.md#x1) Hopper-v5", []),
        ("per seed 0.065–0.096", ["0.065", "0.096"]),
        ("2.2x faster", []),
    ],
)
def test_numbers(text, expected):
    assert rn.numbers(text) == expected


def test_formats():
    assert rn.f1(-13.66) == "−13.7"
    assert rn.f2(-0.001) == "0.00"
    assert rn.steps(3550.0) == "3,550"
    assert rn.sig(2.229e-05, 1) == "0.00002"
    assert rn.sig(32.0, 1) == "30"


def test_main_check_fails_on_a_mismatch(tmp_path, monkeypatch, capsys):
    files = _files(tmp_path)
    (tmp_path / "page.md").write_text(PAGE.replace("| `a` | 1.5 |", "| `a` | 1.4 |"))
    # main looks the declarations up in its own module, the command line's
    monkeypatch.setattr(cli, "declarations", lambda: (_declared(), [rn.Scope("page.md")]))
    assert rn.main(["--check", "--root", str(files.root)]) == 1
    assert "page says '1.4', files say '1.5'" in capsys.readouterr().out
    (tmp_path / "page.md").write_text(PAGE)
    assert rn.main(["--check", "--root", str(files.root)]) == 0


def test_bold_marks_the_highest_value_of_each_column(tmp_path):
    page = (
        "| signal | k = 1 | k = 3 |\n| --- | --- | --- |\n"
        "| x | **0.71** | 0.55 |\n| y | 0.47 | **0.68** |\n"
    )
    (tmp_path / "t.md").write_text(page)
    rows = {"x": ["0.71", "0.55"], "y": ["0.47", "0.68"]}
    table = rn.Table("t.md", "| signal | k = 1 | k = 3 |", lambda f: rows, bold_max=True)
    assert rn.check([table], [rn.Scope("t.md")], rn.Files(tmp_path)) == []
    (tmp_path / "t.md").write_text(page.replace("| 0.55 |", "| **0.55** |"))
    (problem,) = rn.check([table], [rn.Scope("t.md")], rn.Files(tmp_path))
    assert "column 'k = 3'" in problem.where


def test_rows_keyed_by_two_columns(tmp_path):
    page = (
        "| task | method | at 5,500 |\n| --- | --- | --- |\n"
        "| Reacher | `a` | −22.5 |\n| Hopper | `a` | 138.9 |\n"
    )
    (tmp_path / "t.md").write_text(page)
    rows = {"Reacher / a": ["−22.5"], "Hopper / a": ["138.9"]}
    table = rn.Table("t.md", "| task | method | at 5,500 |", lambda f: rows, key_columns=2)
    assert rn.check([table], [rn.Scope("t.md")], rn.Files(tmp_path)) == []
    rows["Hopper / a"] = ["139.0"]
    (problem,) = rn.check([table], [rn.Scope("t.md")], rn.Files(tmp_path))
    assert (problem.quoted, problem.recomputed) == ("138.9", "139.0")
