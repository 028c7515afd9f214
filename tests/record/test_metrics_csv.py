import numpy as np
import pandas as pd
import pytest

from torchrl_cvae.record import MetricsCSV


def test_rows_header_and_pandas(tmp_path):
    path = tmp_path / "run" / "metrics.csv"
    log = MetricsCSV(str(path), ["env_steps", "eval/return_mean", "model/kl"])
    log.write({"env_steps": 250, "eval/return_mean": 12.5})
    log.write({"env_steps": 500, "eval/return_mean": 140.0, "model/kl": 0.25})
    frame = pd.read_csv(path)
    assert list(frame.columns) == ["env_steps", "eval/return_mean", "model/kl"]
    assert frame["env_steps"].tolist() == [250, 500]
    assert pd.isna(frame["model/kl"][0]) and frame["model/kl"][1] == 0.25


def test_reopen_truncate_and_continue(tmp_path):
    path = str(tmp_path / "metrics.csv")
    log = MetricsCSV(path, ["step"])
    for step in range(5):
        log.write({"step": step})
    again = MetricsCSV(path, ["step"])  # a resumed run reopens the file
    assert again.rows == 5
    again.truncate(3)
    again.write({"step": 3})
    assert pd.read_csv(path)["step"].tolist() == [0, 1, 2, 3]


def test_errors(tmp_path):
    path = str(tmp_path / "metrics.csv")
    log = MetricsCSV(path, ["a"])
    with pytest.raises(KeyError, match=r"\['b'\] are not columns"):
        log.write({"b": 1.0})
    with pytest.raises(ValueError, match="has columns"):
        MetricsCSV(path, ["a", "b"])
    with pytest.raises(ValueError, match="cannot keep 3"):
        log.truncate(3)


def test_numpy_floats_are_written_as_numbers(tmp_path):
    log = MetricsCSV(str(tmp_path / "m.csv"), ["a", "b"])
    log.write({"a": np.float64(1.5), "b": np.float32(0.25)})
    assert pd.read_csv(tmp_path / "m.csv")["a"].tolist() == [1.5]
    assert pd.read_csv(tmp_path / "m.csv")["b"].tolist() == [0.25]


def test_a_failed_write_leaves_the_file_as_it_was(tmp_path, monkeypatch):
    import csv as csv_module
    import errno

    path = tmp_path / "metrics.csv"
    log = MetricsCSV(str(path), ["a", "b"])
    log.write({"a": 1, "b": 2})
    before = path.read_bytes()

    class HalfWriter:
        def __init__(self, f):
            self.f = f

        def writerow(self, row):
            self.f.write("3,")  # half a row reaches the file, then the disk is full
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(csv_module, "writer", HalfWriter)
    with pytest.raises(OSError):
        log.write({"a": 3, "b": 4})
    assert path.read_bytes() == before and log.rows == 1
