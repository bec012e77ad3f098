"""Numbers to text, byte for byte as ``np.savetxt`` writes them, in fewer Python steps.

``np.savetxt`` formats one row at a time: it builds a tuple of numpy scalars per row and applies
the row format to it. :func:`format_rows` converts blocks of rows to Python floats at once
(``tolist``) and applies one format string repeated for the whole block, so the formatting runs
in C for thousands of numbers per call. The text is identical (same ``%`` conversions).

:func:`write_tables` writes several tables; a big one (an hour of odometry is 360k rows per
file) is cut into blocks formatted by forked worker processes, one per core, and written in
order (in a single-threaded process without rclpy: the analysis command; else serially).
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import threading
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

_ROWS = 4096  # rows formatted per call
#: Rows (all tables together) from which worker processes pay for their start-up.
PARALLEL_MIN_ROWS = 200_000
_BLOCK_ROWS = 60_000  # rows per worker task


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


@dataclass(frozen=True)
class TextTable:
    """One text file of numbers: ``header`` (a line, if any), then one line per row."""

    path: Path
    columns: NDArray[np.float64]
    formats: tuple[str, ...]
    delimiter: str
    header: str = ""


def _fork_is_safe() -> bool:
    """True in a single-threaded process that never loaded rclpy (the analysis command).

    A forked child of a process with other threads (rclpy's DDS threads in the runner) may
    inherit a lock held by one of them; ``spawn`` and ``forkserver`` would import the main
    module again in every worker. Elsewhere the tables are formatted here, serially.
    """
    return threading.active_count() == 1 and "rclpy" not in sys.modules and os.name == "posix"


def _format_block(args: tuple[NDArray[np.float64], tuple[str, ...], str]) -> bytes:
    return format_rows(*args)


def write_tables(tables: Sequence[TextTable], *, workers: int | None = None) -> None:
    """Write every table; formatted in ``workers`` processes when they are big enough.

    Args:
        tables: The files to write.
        workers: Processes to format in (default: the cores, at most 4; 1 formats here).
    """
    arrays = [np.asarray(t.columns, dtype=np.float64) for t in tables]
    for table, array in zip(tables, arrays, strict=True):
        if array.ndim != 2 or array.shape[1] != len(table.formats):
            msg = f"{table.path.name}: {len(table.formats)} formats for shape {array.shape}"
            raise ValueError(msg)
    n_workers = workers if workers is not None else min(os.cpu_count() or 1, 4)
    total = sum(a.shape[0] for a in arrays)
    if n_workers <= 1 or total < PARALLEL_MIN_ROWS or not _fork_is_safe():
        texts = [
            [format_rows(a, t.formats, t.delimiter)] for t, a in zip(tables, arrays, strict=True)
        ]
    else:
        tasks = [
            (a[lo : lo + _BLOCK_ROWS], t.formats, t.delimiter)
            for t, a in zip(tables, arrays, strict=True)
            for lo in range(0, a.shape[0], _BLOCK_ROWS)
        ]
        context = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(max_workers=n_workers, mp_context=context) as pool:
            blocks = iter(pool.map(_format_block, tasks))
        texts = [[next(blocks) for _ in range(0, a.shape[0], _BLOCK_ROWS)] for a in arrays]
    for table, parts in zip(tables, texts, strict=True):
        with table.path.open("wb") as out:
            if table.header:
                out.write(table.header.encode() + b"\n")
            out.writelines(parts)
