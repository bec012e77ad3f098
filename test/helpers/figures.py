"""Report one reliability figure: a ``RELIABILITY: <name>: <figure>`` line.

The line goes to stdout (``pytest -s`` shows it) and, when the environment variable
``MECANUM_RELIABILITY_LOG`` names a file, is appended to that file, where ``bench/reliability.py``
collects the figures of every reliability test into one table.
"""

from __future__ import annotations

import os
from pathlib import Path


def report(name: str, figure: str) -> None:
    """Print and log ``RELIABILITY: name: figure`` (name without a colon)."""
    line = f"RELIABILITY: {name}: {figure}"
    print(line, flush=True)
    log = os.environ.get("MECANUM_RELIABILITY_LOG")
    if log:
        with Path(log).open("a", encoding="utf-8") as stream:
            stream.write(line + "\n")
