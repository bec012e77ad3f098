"""format_rows writes what np.savetxt writes, byte for byte (mecanum_bringup.textfmt)."""

from __future__ import annotations

import io

import numpy as np
import pytest

from mecanum_bringup import textfmt
from mecanum_bringup.textfmt import TextTable, format_rows, write_tables


@pytest.mark.parametrize(
    ("formats", "delimiter"),
    [(["%.6f"] + ["%.9g"] * 8 + ["%d"], ","), (["%.9f"] + ["%.9g"] * 7, " ")],
)
def test_same_bytes_as_savetxt(formats, delimiter):
    rng = np.random.default_rng(4)
    n = 10_000
    table = rng.normal(size=(n, len(formats))) * rng.choice([1e-9, 1e-3, 1.0, 1e4, 1e12], (n, 1))
    table[:, 0] = 1.7e9 + np.arange(n) * 0.01  # absolute stamps like the TUM files
    table[::7, 1:] = 0.0
    table[:, -1] = np.floor(np.abs(table[:, -1]))
    expected = io.BytesIO()
    np.savetxt(expected, table, fmt=formats, delimiter=delimiter)
    assert format_rows(table, formats, delimiter) == expected.getvalue()


def test_column_count_must_match():
    with pytest.raises(ValueError, match="2 formats"):
        format_rows(np.zeros((3, 3)), ["%d", "%d"], ",")


@pytest.mark.parametrize("workers", [1, 2])
def test_tables_in_worker_processes_are_the_same_files(tmp_path, monkeypatch, workers):
    """A big table is formatted in blocks by worker processes: the same bytes, in order."""
    monkeypatch.setattr(textfmt, "PARALLEL_MIN_ROWS", 1000)
    monkeypatch.setattr(textfmt, "_BLOCK_ROWS", 777)  # blocks that do not divide the rows
    rng = np.random.default_rng(5)
    tables = [
        TextTable(tmp_path / "a.csv", rng.normal(size=(5000, 3)), ("%.6f", "%.9g", "%.9g"), ",",
                  "t_s,x,y"),
        TextTable(tmp_path / "b.tum", rng.normal(size=(3001, 2)), ("%.9f", "%.9g"), " "),
        TextTable(tmp_path / "empty.tum", np.zeros((0, 2)), ("%.9f", "%.9g"), " "),
    ]  # fmt: skip
    write_tables(tables, workers=workers)
    for table in tables:
        expected = io.BytesIO()
        np.savetxt(expected, table.columns, fmt=list(table.formats), delimiter=table.delimiter,
                   header=table.header, comments="")  # fmt: skip
        assert table.path.read_bytes() == expected.getvalue(), table.path.name
