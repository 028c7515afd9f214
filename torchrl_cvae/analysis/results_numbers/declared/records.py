"""The run tables of the experiment records (``results/<experiment>/README.md``)."""

from __future__ import annotations

from torchrl_cvae.analysis.results_numbers import GIVEN, ROOT, Files, Table
from torchrl_cvae.analysis.results_numbers.declared.common import GATING, IP, RE, SW, whole_seconds

#: The experiments whose run table is checked; ``paper150_hopper`` is still running (its table
#: follows the runs as they go); ``planning_mpc``'s tables are declared in
#: :mod:`.planning`.
RECORDS = (IP, RE, SW, GATING)


def _run_rows(f: Files, experiment: str, wall: bool, folder: str = "runs") -> dict[str, list[str]]:
    """Per run folder under ``folder`` (``ampo/seed0``, ``hopper/cvae_mbpo/seed0``): its env
    steps (the last evaluation of its ``metrics.csv``; a run stopped between checkpoints has a
    ``status.json`` of its last checkpoint), and with ``wall`` its wall time (the last
    ``wall_time`` of its ``metrics.csv``) and the time of its last status update (UTC)."""
    import datetime

    out = {}
    runs = f.root / experiment / folder
    for status in sorted(runs.glob("**/status.json")):
        run = status.parent.relative_to(runs).as_posix()
        record = f.json(status.relative_to(f.root).as_posix())
        metrics = f.csv((status.parent / "metrics.csv").relative_to(f.root).as_posix())
        cells = [str(int(metrics.env_steps.max())), GIVEN]
        if wall:
            updated = datetime.datetime.fromtimestamp(record["updated"], datetime.timezone.utc)
            cells += [whole_seconds(metrics.wall_time.max()), updated.strftime("%Y-%m-%d %H:%M")]
        out[run] = [*cells, ""]
    return out


def declared() -> list:
    return [
        Table(
            f"{experiment}/README.md",
            header,
            lambda f, e=experiment, w=wall: _run_rows(f, e, w),
            "each run's status.json and metrics.csv",
            why="the state is a word of status.json; its number-free text is not compared",
        )
        for experiment in RECORDS
        for header, wall in (
            ("| run | env steps | state | wall time (s) | last status update (UTC) | code |", True),
            ("| run | env steps | state | code |", False),
        )
        if header in (ROOT / experiment / "README.md").read_text()
    ] + [
        Table(
            f"{RE}/README.md",
            "| rerun (`runs_mbpo_seed4/`) | env steps | state | code |",
            lambda f: _run_rows(f, RE, False, folder="runs_mbpo_seed4"),
            "each rerun's metrics.csv",
            why="MBPO seed 4's diagnosis reruns, kept apart from runs/; the state is a word",
        )
    ]
