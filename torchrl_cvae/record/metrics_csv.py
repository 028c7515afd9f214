"""A CSV file with one row per evaluation, that a resumed run continues without duplicates."""

from __future__ import annotations

import csv
import os
from collections.abc import Mapping, Sequence


class MetricsCSV:
    """Appends one row of metrics per call to ``path``; columns fixed at construction.

    The header is written once. Values that are missing in a row are left empty. Every row is
    flushed to disk as it is written, so a crash loses nothing already logged. :meth:`truncate`
    drops the rows after a given count: a resumed run truncates to the row count saved in its
    checkpoint and then appends, so no row is duplicated. The file reads with
    ``pandas.read_csv(path)``.

    Args:
        path: the CSV file (its folder is created).
        columns: the column names, in order.

    Examples:
        >>> import tempfile, os
        >>> path = os.path.join(tempfile.mkdtemp(), "metrics.csv")
        >>> log = MetricsCSV(path, ["env_steps", "eval/return_mean"])
        >>> log.write({"env_steps": 250, "eval/return_mean": 150.0})
        >>> log.rows
        1
        >>> open(path).read().splitlines()
        ['env_steps,eval/return_mean', '250,150.0']
    """

    def __init__(self, path: str, columns: Sequence[str]) -> None:
        if len(set(columns)) != len(columns):
            raise ValueError(f"duplicate column names in {list(columns)}.")
        self.path, self.columns = path, list(columns)
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        if os.path.exists(path) and os.path.getsize(path) > 0:
            with open(path, newline="") as f:
                header = next(csv.reader(f))
            if header != self.columns:
                raise ValueError(f"{path} has columns {header}, expected {self.columns}.")
            self.rows = self._count_rows()
        else:
            with open(path, "w", newline="") as f:
                csv.writer(f).writerow(self.columns)
            self.rows = 0

    def write(self, metrics: Mapping[str, float]) -> None:
        """Append ``metrics`` as a row; unknown names raise (they would be silently lost). A write
        that fails (a full disk) leaves the file as it was before the call."""
        unknown = set(metrics) - set(self.columns)
        if unknown:
            raise KeyError(f"metrics {sorted(unknown)} are not columns of {self.path}.")
        row = [_format(metrics.get(column)) for column in self.columns]
        size = os.path.getsize(self.path)
        try:
            with open(self.path, "a", newline="") as f:
                csv.writer(f).writerow(row)
                f.flush()
                os.fsync(f.fileno())
        except OSError:  # a full disk: cut the half-written row, the file stays whole
            os.truncate(self.path, size)
            raise
        self.rows += 1

    def truncate(self, rows: int) -> None:
        """Keep the header and the first ``rows`` rows."""
        with open(self.path, newline="") as f:
            records = list(csv.reader(f))  # counted as csv records, like _count_rows
        if rows > len(records) - 1:
            raise ValueError(f"{self.path} has {len(records) - 1} rows, cannot keep {rows}.")
        tmp = self.path + ".tmp"
        with open(tmp, "w", newline="") as f:
            csv.writer(f).writerows(records[: rows + 1])
            f.flush()
            os.fsync(f.fileno())  # as write() does: the kept rows survive a crash
        os.replace(tmp, self.path)
        self.rows = rows

    def _count_rows(self) -> int:
        with open(self.path, newline="") as f:
            return sum(1 for _ in csv.reader(f)) - 1


def _format(value) -> str:
    # str, not repr: numpy floats are float subclasses whose repr is "np.float64(1.5)"
    return "" if value is None else str(value)
