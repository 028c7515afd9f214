"""The committed files the declarations read, each read once."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from torchrl_cvae.analysis.results_numbers.items import ROOT


class Files:
    """Cached readers of the committed files under ``root``: runs (``metrics.csv`` with their
    ``config.yaml``), CSV and JSON files."""

    def __init__(self, root: Path | str = ROOT):
        self.root = Path(root)
        self._cache: dict = {}

    def cached(self, key, make):
        """``make()``, computed once per ``key``."""
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    def csv(self, path: str) -> pd.DataFrame:
        """A CSV file under the root."""
        return self.cached(("csv", path), lambda: pd.read_csv(self.root / path))

    def json(self, path: str):
        """A JSON file under the root."""
        return self.cached(("json", path), lambda: json.loads((self.root / path).read_text()))

    def runs(self, *paths: str, seeds: tuple[int, ...] | None = None) -> pd.DataFrame:
        """Every evaluation of the runs under ``paths`` (:func:`aggregate.load_runs`), with the
        cost columns and ``model/rounds``."""
        from torchrl_cvae.analysis.aggregate import load_runs
        from torchrl_cvae.analysis.run_tables import COST_COLUMNS

        columns = (*COST_COLUMNS.values(), "model/rounds", "model/rollout_length")

        def load():
            return load_runs(
                [str(self.root / p) for p in paths],
                list(seeds) if seeds is not None else None,
                columns=columns,
            )

        return self.cached(("runs", paths, seeds), load)

    def config(self, run_dir: str, key: str):
        """A value of a run's ``config.yaml`` (dotted ``key``)."""
        from omegaconf import OmegaConf

        cfg = self.cached(
            ("config", run_dir), lambda: OmegaConf.load(Path(run_dir) / "config.yaml")
        )
        return OmegaConf.select(cfg, key, throw_on_missing=True)
