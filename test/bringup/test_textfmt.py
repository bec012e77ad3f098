"""format_rows writes what np.savetxt writes, byte for byte (analysis.textfmt)."""

from __future__ import annotations

import io

import numpy as np
import pytest

from mecanum_bringup.analysis.textfmt import format_rows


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
