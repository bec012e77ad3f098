"""Files of an analysis: ``summary.json``, ``aligned.csv``, TUM files, figures, comparison."""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mecanum_bringup.analysis.result import BagAnalysis
from mecanum_bringup.textfmt import TextTable, write_tables


@dataclass(frozen=True)
class AnalysisOutputs:
    """Files written by :func:`write_outputs`.

    Attributes:
        summary: ``summary.json``.
        aligned_csv: ``aligned.csv`` (one row per aligned sample); beside it ``odom_nees.csv``
            (``t_s,nees`` of ``/odom`` against the true pose) when the bag has both.
        reference_tum: ``reference.tum`` (``timestamp x y z qx qy qz qw``, readable by evo).
        actual_tum: ``actual.tum``.
        figures: Figure name -> PNG path (empty without figures).
    """

    summary: Path
    aligned_csv: Path
    reference_tum: Path
    actual_tum: Path
    figures: dict[str, Path]


def write_outputs(
    result: BagAnalysis,
    out_dir: Path | str,
    *,
    figures: bool = True,
    summary_extra: Mapping[str, Any] | None = None,
) -> AnalysisOutputs:
    """Write the summary, aligned CSV, TUM trajectories and (optionally) figures.

    Args:
        result: An analysis from :func:`analyze_bag`.
        out_dir: Directory (created if needed).
        figures: Also write the PNG figures.
        summary_extra: Keys added to (or replacing those of) ``summary.json``, e.g.
            ``wall_duration_s`` and ``odom_source`` from the runner.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary_path = out / "summary.json"
    summary = result.summary(**dict(summary_extra or {}))
    summary_path.write_text(json.dumps(summary, indent=2, default=_json_default) + "\n")
    csv_path = out / "aligned.csv"
    columns = np.column_stack(
        [
            result.t_s,
            result.reference_xyyaw,
            result.actual_xyyaw,
            result.error_m,
            result.heading_error_rad,
            result.lap_index,
        ]
    )
    header = (
        "t_s,ref_x_m,ref_y_m,ref_yaw_rad,actual_x_m,actual_y_m,actual_yaw_rad,"
        "error_m,heading_error_rad,lap"
    )
    # What np.savetxt would write with these formats, byte for byte.
    fmt = ("%.6f",) + ("%.9g",) * 8 + ("%d",)
    ref_tum, act_tum = out / "reference.tum", out / "actual.tum"
    tum_fmt = ("%.9f",) + ("%.9g",) * 7
    write_tables([
        TextTable(csv_path, columns, fmt, ",", header),
        TextTable(ref_tum, result.reference_tum, tum_fmt, " "),
        TextTable(act_tum, result.actual_tum, tum_fmt, " "),
    ])  # fmt: skip
    if result.odom_nees.size:
        # The NEES time series of /odom against the true pose (mean 3 when honest).
        nees = np.column_stack([result.odom_nees_t_s, result.odom_nees])
        np.savetxt(out / "odom_nees.csv", nees, fmt="%.6f,%.6g", header="t_s,nees", comments="")
    figure_paths: dict[str, Path] = {}
    if figures:
        from mecanum_bringup.analysis.plots import write_figures  # noqa: PLC0415 (slow import)

        figure_paths = write_figures(result, out)
    return AnalysisOutputs(summary_path, csv_path, ref_tum, act_tum, figure_paths)


def _json_default(value: object) -> object:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return str(value)


def write_comparison(results: Sequence[BagAnalysis], path: Path) -> Path:
    """One CSV row per run with the headline metrics (for several bags)."""
    keys = (
        "bag",
        "trajectory",
        "heading",
        "actual_topic",
        "sim_duration_s",
        "mean_error_m",
        "max_error_m",
        "rmse_m",
        "median_error_m",
        "std_error_m",
        "cross_track_mean_m",
    )
    with path.open("w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(keys)
        for r in results:
            s = r.summary()
            writer.writerow([s[k] for k in keys])
    return path
