"""Text tables of analysed runs (cm like the thesis, mm beside)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from mecanum_bringup.analysis.result import THESIS_ERRORS_CM, THESIS_TABLES, BagAnalysis
from mecanum_trajectory.metrics import TrackingErrors


def _cm(value_m: float) -> str:
    return f"{100.0 * value_m:.4g}" if math.isfinite(value_m) else "-"


def _mm(value_m: float) -> str:
    return f"{1000.0 * value_m:.3g}" if math.isfinite(value_m) else "-"


def format_table(
    results: Sequence[BagAnalysis], *, thesis: bool = False, per_lap: bool = True
) -> str:
    """The error table of one or more runs (cm like the thesis, mm beside), as text.

    Args:
        results: Analyses to list, one row each (plus one row per lap with several laps).
        thesis: Add the thesis's Tables II-IV (mean and max error) as rows.
        per_lap: Add a row per lap for runs with more than one lap.
    """
    head = (
        "run",
        "trajectory",
        "actual",
        "samples",
        "dur [s]",
        "mean [cm]",
        "max [cm]",
        "RMSE [cm]",
        "median [cm]",
        "std [cm]",
        "x-track [cm]",
        "mean [mm]",
        "max [mm]",
    )
    rows: list[tuple[str, ...]] = []
    for r in results:
        trajectory = r.trajectory or "?"
        if r.heading:
            trajectory += f" ({r.heading})"
        run = (_run_label(r.bag), trajectory, r.actual_topic)
        rows.append(_row(run, len(r.t_s), r.sim_duration_s, r.errors))
        if per_lap and len(r.laps) > 1:
            for lap in r.laps:
                lap_run = (f"  lap {lap.lap}", "", "")
                rows.append(_row(lap_run, lap.samples, lap.end_s - lap.start_s, lap.errors))
    if thesis:
        for name, (mean_cm, max_cm) in THESIS_ERRORS_CM.items():
            mean, mx = mean_cm / 100.0, max_cm / 100.0
            rows.append(
                (
                    f"thesis Table {THESIS_TABLES[name]}",
                    name,
                    "",
                    "",
                    "",
                    _cm(mean),
                    _cm(mx),
                    "",
                    "",
                    "",
                    "",
                    _mm(mean),
                    _mm(mx),
                )
            )
    widths = [max(len(str(x[i])) for x in (head, *rows)) for i in range(len(head))]
    lines = [
        "  ".join(
            str(v).rjust(w) if i >= 3 else str(v).ljust(w)
            for i, (v, w) in enumerate(zip(row, widths, strict=True))
        )
        for row in (head, *rows)
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _run_label(bag: Path) -> str:
    """The bag's name, or its folder's when the bag is just ``bag`` (as the runner names it)."""
    return bag.parent.name if bag.name == "bag" and bag.parent.name else bag.name


def _row(
    run: tuple[str, str, str], samples: int, duration_s: float, e: TrackingErrors
) -> tuple[str, ...]:
    return (
        *run,
        str(samples),
        f"{duration_s:.1f}",
        _cm(e.mean_m),
        _cm(e.max_m),
        _cm(e.rmse_m),
        _cm(e.median_m),
        _cm(e.std_m),
        _cm(e.cross_track_mean_m),
        _mm(e.mean_m),
        _mm(e.max_m),
    )
