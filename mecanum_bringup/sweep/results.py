"""A sweep's results: the journal of finished runs, ``results.csv``/``.parquet``, the summary.

The driver appends one JSON line per finished run to ``results.jsonl`` as it finishes (the
journal: a restarted sweep skips what it lists); ``results.csv`` (and ``results.parquet`` where
``pyarrow`` is installed) are written from it, one row per run of the current sweep.

Pure: standard library and numpy (pyarrow optional).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mecanum_bringup.sweep.spec import SweepRun
from mecanum_bringup.sweep.task import METRICS

JOURNAL_NAME = "results.jsonl"
CSV_NAME = "results.csv"
PARQUET_NAME = "results.parquet"
SWEEP_JSON_NAME = "sweep.json"
SUMMARY_NAME = "summary.txt"
SEED = "seed"
RUN_COLUMNS: tuple[str, ...] = (
    *METRICS,
    "status",
    "failure_reason",
    "attempts",
    "task_wall_s",
    "host",
    "node_id",
    "ros_domain",
    "out_dir",
)
"""Columns after ``run_id`` and the run's parameters."""


class Journal:
    """``results.jsonl``: one JSON object per finished run, appended as runs finish."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def load(self) -> dict[str, dict[str, Any]]:
        """run_id -> the last row written for it (a truncated last line is ignored)."""
        rows: dict[str, dict[str, Any]] = {}
        if not self.path.exists():
            return rows
        for line in self.path.read_text(encoding="utf-8").splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue  # the line being written when the sweep was killed
            if isinstance(row, dict) and isinstance(row.get("run_id"), str):
                rows[row["run_id"]] = row
        return rows

    def append(self, row: Mapping[str, Any]) -> None:
        """Add one finished run (flushed at once)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a", encoding="utf-8") as f:
            f.write(json.dumps(row, sort_keys=False) + "\n")
            f.flush()


def flat_row(row: Mapping[str, Any], columns: Sequence[str]) -> dict[str, Any]:
    """A journal row as a table row: ``run_id``, the parameter columns, :data:`RUN_COLUMNS`."""
    params = row.get("params", {})
    out: dict[str, Any] = {"run_id": row["run_id"]}
    for name in columns:
        out[name] = params.get(name)
    for name in RUN_COLUMNS:
        out[name] = row.get(name)
    return out


def table_rows(
    runs: Sequence[SweepRun], journal: Mapping[str, Mapping[str, Any]], columns: Sequence[str]
) -> list[dict[str, Any]]:
    """The finished runs of this sweep, in sweep order, as table rows."""
    return [flat_row(journal[r.run_id], columns) for r in runs if r.run_id in journal]


def write_csv(rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """``results.csv``: a header and one row per run (empty cells for None)."""
    header = list(rows[0]) if rows else ["run_id", *RUN_COLUMNS]
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=header)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if v is None else v for k, v in row.items()})
    tmp.replace(path)  # a reader never sees half a file
    return path


def write_parquet(rows: Sequence[Mapping[str, Any]], path: Path) -> Path | None:
    """``results.parquet`` where ``pyarrow`` is installed (None where it is not)."""
    try:
        import pyarrow as pa  # noqa: PLC0415 (optional)
        import pyarrow.parquet as pq  # noqa: PLC0415
    except ImportError:
        return None
    if not rows:
        return None
    columns = {name: [row.get(name) for row in rows] for name in rows[0]}
    pq.write_table(pa.table(columns), path)
    return path


@dataclass(frozen=True)
class GroupSummary:
    """The runs sharing the swept values ``key`` (all but the seed), over their seeds."""

    key: tuple[tuple[str, Any], ...]
    runs: int
    failed: int
    mean_error_m: float | None
    worst_max_error_m: float | None
    worst_seed: Any
    worst_run_id: str | None


def _number(value: Any) -> float | None:
    if value is None or value == "":
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def summarize(rows: Sequence[Mapping[str, Any]], swept: Sequence[str]) -> list[GroupSummary]:
    """Group the runs by the swept parameters other than ``seed``.

    Per group: runs, failed runs, the mean of the runs' mean errors (ok runs), the worst (largest)
    max error and the seed of the run that had it.
    """
    group_by = [c for c in swept if c != SEED]
    groups: dict[tuple[tuple[str, Any], ...], list[Mapping[str, Any]]] = {}
    for row in rows:
        key = tuple((c, row.get(c)) for c in group_by)
        groups.setdefault(key, []).append(row)
    out: list[GroupSummary] = []
    for key, members in groups.items():
        ok = [m for m in members if m.get("status") == "ok"]
        means = [v for v in (_number(m.get("mean_error_m")) for m in ok) if v is not None]
        worst_row: Mapping[str, Any] | None = None
        worst: float | None = None
        for m in ok:
            value = _number(m.get("max_error_m"))
            if value is not None and (worst is None or value > worst):
                worst, worst_row = value, m
        out.append(
            GroupSummary(
                key=key,
                runs=len(members),
                failed=len(members) - len(ok),
                mean_error_m=sum(means) / len(means) if means else None,
                worst_max_error_m=worst,
                worst_seed=None if worst_row is None else worst_row.get(SEED),
                worst_run_id=None if worst_row is None else str(worst_row.get("run_id")),
            )
        )
    return out


def format_summary(groups: Sequence[GroupSummary]) -> str:
    """The summary as a text table (errors in mm)."""
    names = [k for k, _ in groups[0].key] if groups else []
    widths = [max(len(n), *(len(str(dict(g.key)[n])) for g in groups)) + 2 for n in names]

    def mm(value: float | None) -> str:
        return "-" if value is None else f"{value * 1e3:.3f}"

    head = "".join(f"{n:<{w}}" for n, w in zip(names, widths, strict=True))
    head += f"{'runs':>5}{'failed':>8}{'mean [mm]':>11}{'worst [mm]':>12}{'seed of worst':>15}"
    lines = [head, "-" * len(head)]
    for g in groups:
        values = dict(g.key)
        line = "".join(f"{values[n]!s:<{w}}" for n, w in zip(names, widths, strict=True))
        seed = "-" if g.worst_seed is None else str(g.worst_seed)
        line += (
            f"{g.runs:>5}{g.failed:>8}{mm(g.mean_error_m):>11}{mm(g.worst_max_error_m):>12}"
            f"{seed:>15}"
        )
        lines.append(line)
    return "\n".join(lines)


def write_sweep_json(path: Path, info: Mapping[str, Any]) -> Path:
    """``sweep.json``: the engine and the sweep's counts and wall time."""
    path.write_text(json.dumps(info, indent=2, default=str) + "\n", encoding="utf-8")
    return path
