"""``mecanum-analyze``: tracking errors, tables and figures from rosbag2 bags, without ROS.

Reads ``/trajectory/reference`` (the desired pose, ``nav_msgs/Odometry``) and the actual pose
(``/ground_truth/odom`` when the bag has it, else ``/odom``), interpolates the actual pose at the
reference stamps where both overlap in time, and computes the error metrics of
:func:`mecanum_trajectory.metrics.tracking_errors`, for the whole run and per lap.

Times are the messages' header stamps (the node clock of the publisher: simulated time in a
simulation); a topic whose stamps are all zero falls back to the bag timestamps.

:func:`analyze_bag` is the pure function (used in-process by ``mecanum-bringup``);
:func:`write_outputs` writes ``summary.json``, ``aligned.csv``, TUM files and figures; :func:`main`
is the thin command line.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mecanum_bringup import bagio
from mecanum_bringup.errors import AnalysisError, BagError
from mecanum_description.errors import MecanumError
from mecanum_description.interfaces import (
    CMD_VEL,
    GROUND_TRUTH_ODOM,
    ODOM,
    TRAJECTORY_REFERENCE,
    TRAJECTORY_STATUS,
)
from mecanum_trajectory.metrics import TrackingErrors, tracking_errors

REFERENCE_TOPIC = TRAJECTORY_REFERENCE.absolute
ACTUAL_TOPICS = (GROUND_TRUTH_ODOM.absolute, ODOM.absolute)
STATUS_TOPIC = TRAJECTORY_STATUS.absolute
COMMAND_TOPIC = CMD_VEL.absolute

#: The thesis's Tables II-IV: mean and max position error of each trajectory, cm.
THESIS_ERRORS_CM: dict[str, tuple[float, float]] = {
    "lemniscate": (0.53427, 1.2019),
    "square": (2.5511, 4.5986),
    "circle": (0.57503, 1.6669),
}
THESIS_TABLES = {"lemniscate": "II", "square": "III", "circle": "IV"}


@dataclass(frozen=True)
class CommandSeries:
    """Commanded twists from ``/cmd_vel``.

    Attributes:
        t_s: Time of each command (header stamp if stamped and on the run's clock, else bag
            time), shape (M,), s, relative to the analysis time origin.
        twist: (vx, vy, wz) of each command, shape (M, 3), m/s and rad/s.
    """

    t_s: NDArray[np.float64]
    twist: NDArray[np.float64]


@dataclass(frozen=True)
class LapResult:
    """Errors of one lap.

    Attributes:
        lap: Lap number, from 1.
        start_s: Start of the lap, s (relative to the analysis time origin).
        end_s: End of the lap, s.
        samples: Aligned samples in the lap.
        errors: The metrics of the lap.
    """

    lap: int
    start_s: float
    end_s: float
    samples: int
    errors: TrackingErrors


@dataclass(frozen=True)
class BagAnalysis:
    """Everything :func:`analyze_bag` found in one bag.

    Times ``*_t_s`` are seconds relative to ``t0_s``, the first aligned reference stamp.

    Attributes:
        bag: The bag's path.
        reference_topic: Topic of the desired pose.
        actual_topic: Topic of the actual pose.
        trajectory: Trajectory name from ``/trajectory/status`` (None if absent).
        heading: Heading mode from ``/trajectory/status`` (None if absent).
        odom_source: Odometry the controller used, from the status (None if absent).
        t0_s: Absolute time of the first aligned sample, s.
        t_s: Aligned sample times, shape (N,), s.
        reference_xyyaw: Desired pose at each sample (yaw unwrapped), shape (N, 3).
        actual_xyyaw: Interpolated actual pose at each sample (yaw unwrapped), shape (N, 3).
        error_m: Position error at each sample, shape (N,), m.
        heading_error_rad: Heading error (actual - reference, wrapped), shape (N,), rad.
        lap_index: Lap of each sample, from 1, shape (N,).
        errors: Metrics of the whole run (a ``mecanum_trajectory.metrics.TrackingErrors``).
        laps: Metrics per lap.
        sim_duration_s: Span of the reference stamps, s.
        reference_twist_t_s: Times of the reference twists, shape (R,), s.
        reference_twist: Desired (vx, vy, wz), body frame, shape (R, 3).
        actual_twist_t_s: Times of the measured twists, shape (A,), s.
        actual_twist: Measured (vx, vy, wz), body frame, shape (A, 3).
        command: Commanded twists, or None when the bag has no ``/cmd_vel``.
        reference_tum: Full reference trajectory as TUM rows, shape (R, 8).
        actual_tum: Full actual trajectory as TUM rows, shape (A, 8).
        status: The last ``/trajectory/status`` JSON object (empty if none).
    """

    bag: Path
    reference_topic: str
    actual_topic: str
    trajectory: str | None
    heading: str | None
    odom_source: str | None
    t0_s: float
    t_s: NDArray[np.float64]
    reference_xyyaw: NDArray[np.float64]
    actual_xyyaw: NDArray[np.float64]
    error_m: NDArray[np.float64]
    heading_error_rad: NDArray[np.float64]
    lap_index: NDArray[np.int64]
    errors: TrackingErrors
    laps: tuple[LapResult, ...]
    sim_duration_s: float
    reference_twist_t_s: NDArray[np.float64]
    reference_twist: NDArray[np.float64]
    actual_twist_t_s: NDArray[np.float64]
    actual_twist: NDArray[np.float64]
    command: CommandSeries | None
    reference_tum: NDArray[np.float64]
    actual_tum: NDArray[np.float64]
    status: Mapping[str, Any] = field(default_factory=dict)

    def summary(self, **extra: Any) -> dict[str, Any]:
        """The ``summary.json`` content; ``extra`` keys (e.g. ``wall_duration_s``) win."""
        e = self.errors
        out: dict[str, Any] = {
            "bag": str(self.bag),
            "trajectory": self.trajectory,
            "heading": self.heading,
            "odom_source": self.odom_source,
            "reference_topic": self.reference_topic,
            "actual_topic": self.actual_topic,
            "sim_duration_s": self.sim_duration_s,
            "wall_duration_s": None,
            "samples": len(self.t_s),
            "mean_error_m": float(e.mean_m),
            "max_error_m": float(e.max_m),
            "rmse_m": float(e.rmse_m),
            "median_error_m": float(e.median_m),
            "std_error_m": float(e.std_m),
            "cross_track_mean_m": float(e.cross_track_mean_m),
            "cross_track_max_m": float(e.cross_track_max_m),
            "metrics": _metrics_dict(e),
            "laps": [
                {
                    "lap": lap.lap,
                    "start_s": lap.start_s,
                    "end_s": lap.end_s,
                    "samples": lap.samples,
                    "metrics": _metrics_dict(lap.errors),
                }
                for lap in self.laps
            ],
        }
        out.update(extra)
        return out


def _metrics_dict(errors: TrackingErrors) -> dict[str, float]:
    return errors.summary()


# --- analysis --------------------------------------------------------------------------------


def analyze_bag(
    path: Path | str,
    *,
    actual_topic: str | None = None,
    reference_topic: str = REFERENCE_TOPIC,
) -> BagAnalysis:
    """Analyse one bag.

    Args:
        path: rosbag2 directory (or a bare ``.mcap``/``.db3`` file).
        actual_topic: Topic of the actual pose; default ``/ground_truth/odom`` when the bag has
            messages on it, else ``/odom``.
        reference_topic: Topic of the desired pose.

    Returns:
        The aligned samples and metrics.

    Raises:
        BagError: The bag is missing, empty, damaged, or lacks a needed topic.
        AnalysisError: The reference and actual poses do not overlap in time.
    """
    path = Path(path)
    try:
        return _analyze(path, actual_topic, reference_topic)
    except (BagError, AnalysisError) as err:
        msg = f"{path}: {err}"
        raise type(err)(msg) from err
    except ValueError as err:  # e.g. non-finite poses refused by the metrics
        msg = f"{path}: {err}"
        raise AnalysisError(msg) from err


def _analyze(path: Path, actual_topic: str | None, reference_topic: str) -> BagAnalysis:
    with bagio.open_bag(path) as reader:
        topics = bagio.list_topics(reader)
        if sum(t.count for t in topics.values()) == 0:
            msg = "bag is empty (no messages)"
            raise BagError(msg)
        actual_topic = actual_topic or _default_actual(topics)
        for topic in (reference_topic, actual_topic):
            info = topics.get(topic)
            if info is None or info.count == 0:
                have = ", ".join(sorted(t for t, i in topics.items() if i.count)) or "none"
                msg = f"no messages on {topic} (topics with messages: {have})"
                raise BagError(msg)
            if info.msgtype != bagio.ODOMETRY_TYPE:
                msg = f"{topic} is {info.msgtype}, expected {bagio.ODOMETRY_TYPE}"
                raise BagError(msg)
        reference = bagio.decode_odometry(bagio.read_raw(reader, reference_topic))
        actual = bagio.decode_odometry(bagio.read_raw(reader, actual_topic))
        status = _read_status(reader, topics)
        command_raw = _read_commands(reader, topics)
    return _align_and_measure(
        path,
        reference_topic=reference_topic,
        actual_topic=actual_topic,
        reference=reference,
        actual=actual,
        status=status,
        command_raw=command_raw,
    )


def _default_actual(topics: Mapping[str, bagio.TopicInfo]) -> str:
    for topic in ACTUAL_TOPICS:
        info = topics.get(topic)
        if info is not None and info.count > 0:
            return topic
    return ACTUAL_TOPICS[-1]


def _times_s(odom: bagio.OdometryArrays) -> NDArray[np.float64]:
    stamps = odom.stamp_ns if np.any(odom.stamp_ns) else odom.log_time_ns
    return stamps.astype(np.float64) * 1e-9


def _xyyaw(odom: bagio.OdometryArrays) -> NDArray[np.float64]:
    return np.column_stack([odom.position[:, 0], odom.position[:, 1], np.unwrap(odom.yaw_rad)])


def _tum(t_s: NDArray[np.float64], odom: bagio.OdometryArrays) -> NDArray[np.float64]:
    return np.column_stack([t_s, odom.position, odom.orientation_xyzw])


def _body_twist(odom: bagio.OdometryArrays) -> NDArray[np.float64]:
    return np.column_stack([odom.linear[:, 0], odom.linear[:, 1], odom.angular[:, 2]])


def _read_status(
    reader: Any, topics: Mapping[str, bagio.TopicInfo]
) -> list[tuple[float, dict[str, Any]]]:
    """(bag time s, JSON object) of every parseable status message."""
    info = topics.get(STATUS_TOPIC)
    if info is None or info.count == 0 or info.msgtype != "std_msgs/msg/String":
        return []
    raw = bagio.read_raw(reader, STATUS_TOPIC)
    out: list[tuple[float, dict[str, Any]]] = []
    for t_ns, msg in zip(raw.log_time_ns, bagio.deserialize_all(raw), strict=True):
        try:
            obj = json.loads(msg.data)
        except (ValueError, TypeError):
            continue
        if isinstance(obj, dict):
            out.append((float(t_ns) * 1e-9, obj))
    return out


def _read_commands(
    reader: Any, topics: Mapping[str, bagio.TopicInfo]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None:
    """Header stamps (s), bag times (s) and twists (M, 3) of ``/cmd_vel``.

    A plain Twist has no header: its stamps are its bag times.
    """
    info = topics.get(COMMAND_TOPIC)
    if info is None or info.count == 0:
        return None
    if info.msgtype not in ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped"):
        return None
    raw = bagio.read_raw(reader, COMMAND_TOPIC)
    msgs = bagio.deserialize_all(raw)
    bag_times = raw.log_time_ns.astype(np.float64) * 1e-9
    stamps = bag_times.copy()
    twist = np.zeros((len(msgs), 3))
    for i, m in enumerate(msgs):
        if hasattr(m, "twist"):
            stamps[i] = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
            m = m.twist  # noqa: PLW2901 (TwistStamped -> Twist)
        twist[i] = (m.linear.x, m.linear.y, m.angular.z)
    return stamps, bag_times, twist


def _command_series(
    command_raw: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
    ref_t: NDArray[np.float64],
    t0: float,
) -> CommandSeries:
    """Commands on the reference's time axis.

    Header stamps are used when most of them fall within the run (else the bag times, e.g. a
    recorder on another clock); commands outside the run (a stop stamped with another clock at
    shutdown) are dropped.
    """
    stamps, bag_times, twist = command_raw
    low, high = float(ref_t[0]) - 1.0, float(ref_t[-1]) + 1.0

    def inside(t: NDArray[np.float64]) -> NDArray[np.bool_]:
        return (t >= low) & (t <= high)

    times = stamps if inside(stamps).sum() >= inside(bag_times).sum() else bag_times
    keep = inside(times)
    return CommandSeries(times[keep] - t0, twist[keep])


def _monotonic(t_s: NDArray[np.float64]) -> NDArray[np.int64]:
    """Indices that sort ``t_s`` and drop repeated stamps (np.interp needs increasing x)."""
    order = np.argsort(t_s, kind="stable")
    keep = np.ones(order.size, dtype=bool)
    keep[1:] = np.diff(t_s[order]) > 0.0
    return order[keep]


def _align_and_measure(
    path: Path,
    *,
    reference_topic: str,
    actual_topic: str,
    reference: bagio.OdometryArrays,
    actual: bagio.OdometryArrays,
    status: list[tuple[float, dict[str, Any]]],
    command_raw: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None,
) -> BagAnalysis:
    ref_t_all, act_t_all = _times_s(reference), _times_s(actual)
    ref_i, act_i = _monotonic(ref_t_all), _monotonic(act_t_all)
    ref_t, act_t = ref_t_all[ref_i], act_t_all[act_i]
    ref_pose, act_pose = _xyyaw(reference)[ref_i], _xyyaw(actual)[act_i]
    inside = (ref_t >= act_t[0]) & (ref_t <= act_t[-1])
    if int(inside.sum()) < 2:
        msg = (
            f"no overlap in time between {reference_topic} "
            f"[{ref_t[0]:.3f}, {ref_t[-1]:.3f}] s and {actual_topic} "
            f"[{act_t[0]:.3f}, {act_t[-1]:.3f}] s"
        )
        raise AnalysisError(msg)
    t_abs = ref_t[inside]
    ref_xyyaw = ref_pose[inside]
    act_xyyaw = np.column_stack([np.interp(t_abs, act_t, act_pose[:, k]) for k in range(3)])
    t0 = float(t_abs[0])
    t_rel = t_abs - t0
    lap_s, lap_start_s = _lap_timing(status, t0)
    path_xy = _reference_path(ref_t - t0, ref_pose, lap_s, lap_start_s)
    errors = tracking_errors(t_rel, act_xyyaw, ref_xyyaw, reference_path=path_xy)
    last = status[-1][1] if status else {}
    lap_index, laps = _laps(
        t_rel,
        errors,
        lap_s=lap_s,
        start_rel=lap_start_s,
        n_laps=_lap_count(status),
    )
    command = None
    if command_raw is not None:
        command = _command_series(command_raw, ref_t, t0)
    return BagAnalysis(
        bag=path,
        reference_topic=reference_topic,
        actual_topic=actual_topic,
        trajectory=_str_or_none(last.get("trajectory")),
        heading=_str_or_none(last.get("heading")),
        odom_source=_str_or_none(last.get("odom_source")),
        t0_s=t0,
        t_s=t_rel,
        reference_xyyaw=ref_xyyaw,
        actual_xyyaw=act_xyyaw,
        error_m=errors.position_error_m,
        heading_error_rad=errors.heading_error_rad,
        lap_index=lap_index,
        errors=errors,
        laps=laps,
        sim_duration_s=float(ref_t[-1] - ref_t[0]),
        reference_twist_t_s=ref_t_all - t0,
        reference_twist=_body_twist(reference),
        actual_twist_t_s=act_t_all - t0,
        actual_twist=_body_twist(actual),
        command=command,
        reference_tum=_tum(ref_t_all, reference),
        actual_tum=_tum(act_t_all, actual),
        status=last,
    )


def _str_or_none(value: object) -> str | None:
    return None if value is None else str(value)


def _reference_path(
    t_rel: NDArray[np.float64],
    pose: NDArray[np.float64],
    lap_s: float | None,
    lap_start_s: float,
) -> NDArray[np.float64]:
    """The reference path for the cross-track error: one lap of it when laps are known.

    Every lap follows the same path; one lap keeps the nearest-segment search short.
    """
    if lap_s is not None:
        one_lap = (t_rel >= lap_start_s) & (t_rel <= lap_start_s + lap_s)
        if int(one_lap.sum()) >= 2:
            return pose[one_lap, :2]
    return pose[:, :2]


def _laps(
    t_rel: NDArray[np.float64],
    whole: TrackingErrors,
    *,
    lap_s: float | None,
    start_rel: float,
    n_laps: int | None,
) -> tuple[NDArray[np.int64], tuple[LapResult, ...]]:
    """Lap of each sample and the metrics per lap (one lap without lap data in the status)."""
    if lap_s is None:
        lap_index = np.ones(t_rel.size, dtype=np.int64)
    else:
        lap_index = np.floor((t_rel - start_rel) / lap_s).astype(np.int64) + 1
        lap_index = np.clip(lap_index, 1, n_laps if n_laps is not None else None)
    laps: list[LapResult] = []
    for lap in np.unique(lap_index):
        rows = np.flatnonzero(lap_index == lap)
        if rows.size < 2:
            continue
        errors = whole.subset(rows)
        start = float(t_rel[rows[0]]) if lap_s is None else start_rel + (int(lap) - 1) * lap_s
        laps.append(LapResult(int(lap), start, float(t_rel[rows[-1]]), int(rows.size), errors))
    return lap_index, tuple(laps)


def _lap_timing(
    status: list[tuple[float, dict[str, Any]]], t0: float
) -> tuple[float | None, float]:
    durations = [
        float(o["lap_duration_s"])
        for _, o in status
        if isinstance(o.get("lap_duration_s"), (int, float)) and o["lap_duration_s"] > 0
    ]
    if not durations:
        return None, 0.0
    # The trajectory started at (bag time - trajectory time) of the running status messages.
    starts = [
        t - float(o["t_s"]) - t0
        for t, o in status
        if o.get("state") == "running" and isinstance(o.get("t_s"), (int, float))
    ]
    return durations[-1], float(np.median(starts)) if starts else 0.0


def _lap_count(status: list[tuple[float, dict[str, Any]]]) -> int | None:
    counts = [int(o["laps"]) for _, o in status if isinstance(o.get("laps"), int) and o["laps"] > 0]
    return counts[-1] if counts else None


# --- outputs ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class AnalysisOutputs:
    """Files written by :func:`write_outputs`.

    Attributes:
        summary: ``summary.json``.
        aligned_csv: ``aligned.csv`` (one row per aligned sample).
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
    fmt = ["%.6f"] + ["%.9g"] * 8 + ["%d"]
    np.savetxt(csv_path, columns, fmt=fmt, delimiter=",", header=header, comments="")
    ref_tum, act_tum = out / "reference.tum", out / "actual.tum"
    tum_fmt = ["%.9f"] + ["%.9g"] * 7
    np.savetxt(ref_tum, result.reference_tum, fmt=tum_fmt)
    np.savetxt(act_tum, result.actual_tum, fmt=tum_fmt)
    figure_paths: dict[str, Path] = {}
    if figures:
        from mecanum_bringup.plots import write_figures  # noqa: PLC0415 (matplotlib is slow)

        figure_paths = write_figures(result, out)
    return AnalysisOutputs(summary_path, csv_path, ref_tum, act_tum, figure_paths)


def _json_default(value: object) -> object:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return str(value)


# --- tables ----------------------------------------------------------------------------------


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


# --- command line ----------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """The ``mecanum-analyze`` argument parser."""
    parser = argparse.ArgumentParser(
        prog="mecanum-analyze",
        description=(
            "Tracking errors, tables and figures from rosbag2 bags of mecanum runs "
            "(no ROS needed). Exit status 1 and one line on stderr for a bag that cannot be "
            "analysed."
        ),
    )
    parser.add_argument("bags", nargs="+", type=Path, metavar="BAG", help="rosbag2 directory")
    parser.add_argument(
        "--actual",
        default=None,
        metavar="TOPIC",
        help="actual pose topic (default: /ground_truth/odom when present, else /odom)",
    )
    parser.add_argument(
        "--reference", default=REFERENCE_TOPIC, metavar="TOPIC", help="desired pose topic"
    )
    parser.add_argument(
        "-o",
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output directory (default: BAG_analysis beside each bag; with several bags, "
        "one sub-directory per bag)",
    )
    parser.add_argument("--thesis", action="store_true", help="add the thesis's Tables II-IV")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    return parser


def _out_dir(bag: Path, out: Path | None, several: bool) -> Path:
    if out is None:
        return bag.parent / f"{bag.name}_analysis"
    return out / bag.name if several else out


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``mecanum-analyze``."""
    args = build_parser().parse_args(argv)
    results: list[BagAnalysis] = []
    written: list[tuple[Path, AnalysisOutputs]] = []
    several = len(args.bags) > 1
    failed = False
    for bag in args.bags:
        try:
            result = analyze_bag(bag, actual_topic=args.actual, reference_topic=args.reference)
            outputs = write_outputs(
                result, _out_dir(bag, args.out, several), figures=not args.no_figures
            )
        except MecanumError as err:
            print(f"error: {err}", file=sys.stderr)
            failed = True
            continue
        except Exception as err:  # a CLI prints one line, never a traceback
            print(f"error: {bag}: {type(err).__name__}: {err}", file=sys.stderr)
            failed = True
            continue
        results.append(result)
        written.append((bag, outputs))
    if results:
        print(format_table(results, thesis=args.thesis))
        for bag, outputs in written:
            print(f"{bag}: summary {outputs.summary}")
            for name, fig in outputs.figures.items():
                print(f"{bag}: figure {name} {fig}")
        if several and args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            write_comparison(results, args.out / "comparison.csv")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
