"""Pure alignment and measurement: decoded poses in, a :class:`BagAnalysis` out.

The actual pose is interpolated at the reference stamps where both overlap in time; laps come
from ``/trajectory/status``; the metrics are those of
:func:`mecanum_trajectory.metrics.tracking_errors`. Times are the messages' header stamps (a
topic whose stamps are all zero falls back to the bag timestamps). No file I/O here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from mecanum_bringup.analysis.result import BagAnalysis, CommandSeries, LapResult
from mecanum_bringup.bagio.odometry_cdr import OdometryArrays
from mecanum_bringup.errors import AnalysisError
from mecanum_trajectory.metrics import TrackingErrors, tracking_errors


class CommandSamples(NamedTuple):
    """The ``/cmd_vel`` messages of a bag.

    Attributes:
        stamp_s: Header stamps (bag times for a plain Twist), shape (M,), s.
        bag_time_s: Bag times, shape (M,), s.
        twist: (vx, vy, wz), shape (M, 3), m/s and rad/s.
    """

    stamp_s: NDArray[np.float64]
    bag_time_s: NDArray[np.float64]
    twist: NDArray[np.float64]


def _times_s(odom: OdometryArrays) -> NDArray[np.float64]:
    stamps = odom.stamp_ns if np.any(odom.stamp_ns) else odom.log_time_ns
    return stamps.astype(np.float64) * 1e-9


def _xyyaw(odom: OdometryArrays) -> NDArray[np.float64]:
    return np.column_stack([odom.position[:, 0], odom.position[:, 1], np.unwrap(odom.yaw_rad)])


def _tum(t_s: NDArray[np.float64], odom: OdometryArrays) -> NDArray[np.float64]:
    return np.column_stack([t_s, odom.position, odom.orientation_xyzw])


def _body_twist(odom: OdometryArrays) -> NDArray[np.float64]:
    return np.column_stack([odom.linear[:, 0], odom.linear[:, 1], odom.angular[:, 2]])


def _command_series(
    command_raw: CommandSamples,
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


def align_and_measure(
    path: Path,
    *,
    reference_topic: str,
    actual_topic: str,
    reference: OdometryArrays,
    actual: OdometryArrays,
    status: list[tuple[float, dict[str, Any]]],
    command_raw: CommandSamples | None,
    warnings: tuple[str, ...] = (),
) -> BagAnalysis:
    """Interpolate the actual pose at the reference stamps and measure the errors.

    Args:
        path: The bag (kept in the result).
        reference_topic: Topic of ``reference``.
        actual_topic: Topic of ``actual``.
        reference: Decoded desired poses.
        actual: Decoded actual poses.
        status: (bag time s, JSON object) of each ``/trajectory/status`` message.
        command_raw: The ``/cmd_vel`` samples, or None.
        warnings: Notes carried into the result.

    Raises:
        AnalysisError: The two poses do not overlap in time.
    """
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
        warnings=warnings,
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
