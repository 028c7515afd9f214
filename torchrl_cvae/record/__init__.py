"""Run records: the per-evaluation metrics CSV."""

from torchrl_cvae.record.metrics_csv import MetricsCSV

__all__ = ["MetricsCSV"]
