"""Numbers to text, byte for byte as ``np.savetxt`` writes them, in fewer Python steps.

``np.savetxt`` formats one row at a time: it builds a tuple of numpy scalars per row and applies
the row format to it. :func:`format_rows` converts blocks of rows to Python floats at once
(``tolist``) and applies one format string repeated for the whole block, so the formatting runs
in C for thousands of numbers per call. The text is identical (same ``%`` conversions).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

_ROWS = 4096  # rows formatted per call


def format_rows(columns: NDArray[np.float64], formats: Sequence[str], delimiter: str) -> bytes:
    """The text ``delimiter.join(formats) % tuple(row)`` plus a newline of every row, joined.

    Args:
        columns: The table, shape (N, C).
        formats: One ``%`` conversion per column (``%.9g``, ``%.6f``, ``%d``, ...).
        delimiter: Text between fields.

    Raises:
        ValueError: A column count that differs from the number of formats.
    """
    table = np.asarray(columns, dtype=np.float64)
    if table.ndim != 2 or table.shape[1] != len(formats):
        msg = f"{len(formats)} formats for a table of shape {table.shape}"
        raise ValueError(msg)
    row = delimiter.join(formats) + "\n"
    out: list[str] = []
    for lo in range(0, table.shape[0], _ROWS):
        block = table[lo : lo + _ROWS]
        out.append((row * block.shape[0]) % tuple(block.ravel().tolist()))
    return "".join(out).encode()
