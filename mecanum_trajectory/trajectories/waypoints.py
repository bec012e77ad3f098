"""A smooth path through waypoints (:class:`Waypoints`), read from CSV or YAML files."""

from __future__ import annotations

import bisect
import csv
import math
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from mecanum_trajectory.errors import TrajectoryError, WaypointFileError
from mecanum_trajectory.trajectories.base import (
    FloatArray,
    Heading,
    HeadingMode,
    Trajectory,
    Vec3,
    positive,
    split_heading,
    tangent_heading,
    tangent_heading_at,
)
from mecanum_trajectory.trajectories.limits import TrajectoryLimits, apply_limits


def _clamped_spline(
    t: FloatArray, y: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Cubic spline through (t_i, y_i) with zero slope at both ends (start and end at rest).

    Returns:
        Per-interval coefficients ``(c0, c1, c2, c3)`` of ``y = c0 + c1 u + c2 u^2 + c3 u^3``
        with ``u = t - t_i``; shapes (n-1, k) for y of shape (n, k).
    """
    n = t.shape[0]
    h = np.diff(t)
    # Tridiagonal system for the second derivatives m_i (clamped ends: y'(t_0) = y'(t_n) = 0).
    lower, diag, upper = np.zeros(n), np.zeros(n), np.zeros(n)
    rhs = np.zeros_like(y)
    slope = np.diff(y, axis=0) / h[:, None]
    diag[0], upper[0], rhs[0] = 2.0 * h[0], h[0], 6.0 * slope[0]
    diag[-1], lower[-1], rhs[-1] = 2.0 * h[-1], h[-1], -6.0 * slope[-1]
    for i in range(1, n - 1):
        lower[i], diag[i], upper[i] = h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]
        rhs[i] = 6.0 * (slope[i] - slope[i - 1])
    # Thomas algorithm (the system is diagonally dominant).
    c_prime, d_prime = np.zeros(n), np.zeros_like(y)
    c_prime[0], d_prime[0] = upper[0] / diag[0], rhs[0] / diag[0]
    for i in range(1, n):
        denom = diag[i] - lower[i] * c_prime[i - 1]
        c_prime[i] = upper[i] / denom
        d_prime[i] = (rhs[i] - lower[i] * d_prime[i - 1]) / denom
    m = np.zeros_like(y)
    m[-1] = d_prime[-1]
    for i in range(n - 2, -1, -1):
        m[i] = d_prime[i] - c_prime[i] * m[i + 1]
    hh = h[:, None]
    c0 = y[:-1]
    c1 = slope - hh * (2.0 * m[:-1] + m[1:]) / 6.0
    c2 = m[:-1] / 2.0
    c3 = (m[1:] - m[:-1]) / (6.0 * hh)
    return c0, c1, c2, c3


class Waypoints(Trajectory):
    """A smooth path through waypoints: a clamped cubic spline in time (C2, at rest at both ends).

    Without times the points are timed by their chord length at ``cruise_speed_m_s`` (the first
    and last intervals get 1.5x the time, since a spline starting from rest needs it); pass
    ``limits`` with ``fit_to_limits=True`` to slow the result down until it fits. With a yaw per
    waypoint the heading is the spline of the (unwrapped) yaws and ``heading`` is not used.

    Args:
        points_xy_m: Waypoints, shape (N, 2), N >= 2, m.
        times_s: Strictly increasing times of the waypoints, shape (N,), s; None to derive.
        yaws_rad: Yaw at each waypoint, shape (N,), rad; None to follow ``heading``.
        cruise_speed_m_s: Speed used to derive times, m/s.
        heading: Heading mode or yaw function (without ``yaws_rad``).
        yaw_rad: The fixed yaw, or the offset added to the direction of travel, rad.
        name: Name for logs (e.g. the file name).
        limits: Check the reference against these limits at construction (None: no check).
        fit_to_limits: Slow down to fit the limits instead of raising.
    """

    def __init__(
        self,
        points_xy_m: ArrayLike,
        *,
        times_s: ArrayLike | None = None,
        yaws_rad: ArrayLike | None = None,
        cruise_speed_m_s: float = 0.2,
        heading: Heading = HeadingMode.FIXED,
        yaw_rad: float = 0.0,
        name: str = "waypoints",
        limits: TrajectoryLimits | None = None,
        fit_to_limits: bool = False,
    ) -> None:
        mode, function = split_heading(heading)
        super().__init__(name, yaw_function=function)
        points = np.asarray(points_xy_m, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 2 or points.shape[0] < 2:
            msg = f"waypoints '{name}': need an (N, 2) array with N >= 2, got shape {points.shape}"
            raise TrajectoryError(msg)
        if not np.all(np.isfinite(points)):
            msg = f"waypoints '{name}': coordinates must be finite"
            raise TrajectoryError(msg)
        if times_s is None:
            chord = np.hypot(*np.diff(points, axis=0).T)
            if np.any(chord <= 0.0):
                i = int(np.argmin(chord))
                msg = f"waypoints '{name}': points {i} and {i + 1} coincide (no times given)"
                raise TrajectoryError(msg)
            dt = chord / positive("cruise_speed_m_s", cruise_speed_m_s)
            dt[0] *= 1.5
            dt[-1] *= 1.5
            times = np.concatenate([[0.0], np.cumsum(dt)])
        else:
            times = np.asarray(times_s, dtype=np.float64).reshape(-1)
            if times.shape[0] != points.shape[0] or not np.all(np.isfinite(times)):
                msg = f"waypoints '{name}': need one finite time per point"
                raise TrajectoryError(msg)
            bad = np.flatnonzero(np.diff(times) <= 0.0)
            if bad.size:
                i = int(bad[0])
                msg = (
                    f"waypoints '{name}': times must increase, but t[{i + 1}] = {times[i + 1]}"
                    f" <= t[{i}] = {times[i]}"
                )
                raise TrajectoryError(msg)
            times = times - times[0]
        columns = [points]
        self._has_yaw = yaws_rad is not None
        if yaws_rad is not None:
            yaws = np.asarray(yaws_rad, dtype=np.float64).reshape(-1)
            if yaws.shape[0] != points.shape[0] or not np.all(np.isfinite(yaws)):
                msg = f"waypoints '{name}': need one finite yaw per point"
                raise TrajectoryError(msg)
            columns.append(np.unwrap(yaws)[:, None])
        self.heading_mode = mode
        self.yaw_rad = float(yaw_rad)
        self.points_xy_m = points
        self.times_s = times
        self._coef = _clamped_spline(times, np.hstack(columns))
        # The scalar path's copy: per interval, (c0, c1, c2, c3) as tuples of floats.
        self._times_list = tuple(float(v) for v in times)
        self._coef_rows = tuple(zip(*(c.tolist() for c in self._coef), strict=True))
        apply_limits(self, limits, fit_to_limits=fit_to_limits)

    @property
    def _base_duration_s(self) -> float:
        return float(self.times_s[-1])

    def _evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        i = np.clip(np.searchsorted(self.times_s, t_s, side="right") - 1, 0, len(self.times_s) - 2)
        u = (t_s - self.times_s[i])[:, None]
        c0, c1, c2, c3 = (c[i] for c in self._coef)
        p = c0 + u * (c1 + u * (c2 + u * c3))
        v = c1 + u * (2.0 * c2 + 3.0 * u * c3)
        a = 2.0 * c2 + 6.0 * u * c3
        j = np.broadcast_to(6.0 * c3, p.shape)
        n = t_s.shape[0]
        pose, vel, acc = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        pose[:, :2], vel[:, :2], acc[:, :2] = p[:, :2], v[:, :2], a[:, :2]
        if self._has_yaw:
            pose[:, 2], vel[:, 2], acc[:, 2] = p[:, 2], v[:, 2], a[:, 2]
        elif self.heading_mode is HeadingMode.TANGENT:
            pose[:, 2], vel[:, 2], acc[:, 2] = tangent_heading(
                v[:, :2], a[:, :2], j[:, :2], self.yaw_rad
            )
        else:
            pose[:, 2], vel[:, 2], acc[:, 2] = self.yaw_rad, 0.0, 0.0
        return pose, vel, acc

    def _evaluate_at(self, t_s: float) -> tuple[Vec3, Vec3, Vec3]:
        times = self._times_list
        i = min(max(bisect.bisect_right(times, t_s) - 1, 0), len(times) - 2)
        u = t_s - times[i]
        rows = self._coef_rows[i]
        p = [c0 + u * (c1 + u * (c2 + u * c3)) for c0, c1, c2, c3 in zip(*rows, strict=True)]
        v = [c1 + u * (2.0 * c2 + 3.0 * u * c3) for _, c1, c2, c3 in zip(*rows, strict=True)]
        a = [2.0 * c2 + 6.0 * u * c3 for _, _, c2, c3 in zip(*rows, strict=True)]
        if self._has_yaw:
            yaw, rate, accel = p[2], v[2], a[2]
        elif self.heading_mode is HeadingMode.TANGENT:
            jerk = (6.0 * rows[3][0], 6.0 * rows[3][1])
            yaw, rate, accel = tangent_heading_at((v[0], v[1]), (a[0], a[1]), jerk, self.yaw_rad)
        else:
            yaw, rate, accel = self.yaw_rad, 0.0, 0.0
        return (p[0], p[1], yaw), (v[0], v[1], rate), (a[0], a[1], accel)

    @classmethod
    def from_file(cls, path: str | Path, **kwargs: object) -> Waypoints:
        """Read waypoints from a CSV (header ``x,y[,yaw][,t]``) or YAML file.

        YAML: a list of mappings ``[{x: 0, y: 0}, ...]``, or a mapping with such a list under
        ``waypoints``. Other keyword arguments go to the constructor.

        Raises:
            WaypointFileError: Missing file, missing column, or a value that is not a number;
                the message names the file and the row.
        """
        file = Path(path)
        rows = _read_waypoint_rows(file)
        table = _waypoint_table(file, rows)
        return cls(
            table["xy"],
            times_s=table.get("t"),
            yaws_rad=table.get("yaw"),
            name=file.name,
            **kwargs,  # type: ignore[arg-type]
        )


def _read_waypoint_rows(file: Path) -> list[dict[str, object]]:
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as err:
        msg = f"{file}: cannot read waypoint file: {err.strerror or err}"
        raise WaypointFileError(msg) from err
    except UnicodeDecodeError as err:
        msg = f"{file}: not a text file (byte {err.start} is not UTF-8)"
        raise WaypointFileError(msg) from err
    suffix = file.suffix.lower()
    if suffix == ".csv":
        reader = csv.DictReader(line for line in text.splitlines() if line.strip())
        return [{(k or "").strip().lower(): v for k, v in row.items()} for row in reader]
    if suffix in (".yaml", ".yml"):
        import yaml  # noqa: PLC0415 (only needed for YAML files)

        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as err:
            msg = f"{file}: not valid YAML: {err}"
            raise WaypointFileError(msg) from err
        if isinstance(data, dict) and "waypoints" in data:
            data = data["waypoints"]
        if not isinstance(data, list) or not all(isinstance(r, dict) for r in data):
            msg = f"{file}: expected a list of {{x, y[, yaw][, t]}} mappings (or under 'waypoints')"
            raise WaypointFileError(msg)
        return [{str(k).strip().lower(): v for k, v in r.items()} for r in data]
    msg = f"{file}: unknown waypoint file type '{suffix}' (use .csv, .yaml or .yml)"
    raise WaypointFileError(msg)


def _waypoint_table(file: Path, rows: list[dict[str, object]]) -> dict[str, FloatArray]:
    if len(rows) < 2:
        msg = f"{file}: need at least 2 waypoints, found {len(rows)}"
        raise WaypointFileError(msg)
    present = set(rows[0])
    missing = [c for c in ("x", "y") if c not in present]
    if missing:
        found = ", ".join(sorted(c for c in present if c)) or "none"
        msg = (
            f"{file}: missing column(s) {', '.join(missing)}; found: {found}; need x, y[, yaw][, t]"
        )
        raise WaypointFileError(msg)
    columns = [c for c in ("x", "y", "yaw", "t") if c in present]
    values = np.empty((len(rows), len(columns)))
    for r, row in enumerate(rows):
        # Row numbers as a user sees them: CSV line 1 is the header, YAML items count from 1.
        where = f"row {r + 2}" if file.suffix.lower() == ".csv" else f"waypoint {r + 1}"
        for c, name in enumerate(columns):
            raw = row.get(name)
            try:
                if isinstance(raw, bool) or raw is None:
                    raise ValueError
                number = float(raw)  # type: ignore[arg-type]
            except (TypeError, ValueError):
                msg = f"{file}: {where}: column '{name}' is not a number: {raw!r}"
                raise WaypointFileError(msg) from None
            if not math.isfinite(number):
                msg = f"{file}: {where}: column '{name}' is not finite: {raw!r}"
                raise WaypointFileError(msg)
            values[r, c] = number
    out = {"xy": values[:, :2]}
    for name in ("yaw", "t"):
        if name in columns:
            out[name] = values[:, columns.index(name)]
    return out
