"""The thesis's curves and the square: :class:`Lemniscate`, :class:`Circle`, :class:`Square`.

``n`` in the thesis's equations is the time ``t``:

* :class:`Lemniscate`: thesis eqs 19-22, ``x = X0 + a sin(w t)``, ``y = Y0 + b sin(2 w t)``;
* :class:`Circle`: thesis eqs 23-26, ``x = X0 + r sin(w t)``, ``y = Y0 + r cos(w t)`` (clockwise);
* :class:`Square`: stop-and-go along each side with a smooth (raised-cosine) speed profile, and in
  ``tangent`` heading mode a turn on the spot at each corner within the turn-rate limit.

By default the curves start at the origin, so a robot that starts at the origin starts on them.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from mecanum_trajectory.errors import TrajectoryError
from mecanum_trajectory.trajectories.base import (
    CurveTrajectory,
    FloatArray,
    Heading,
    HeadingMode,
    Trajectory,
    Vec2,
    Vec3,
    positive,
    split_heading,
)
from mecanum_trajectory.trajectories.limits import TrajectoryLimits, apply_limits


def _omega(
    omega_rad_s: float | None, peak_speed_m_s: float | None, speed_per_omega: float
) -> float:
    """Angular frequency from either itself or the peak speed (speed = omega * factor)."""
    if (omega_rad_s is None) == (peak_speed_m_s is None):
        msg = "give exactly one of omega_rad_s and peak_speed_m_s"
        raise TrajectoryError(msg)
    if omega_rad_s is not None:
        return positive("omega_rad_s", omega_rad_s)
    return positive("peak_speed_m_s", peak_speed_m_s) / speed_per_omega  # type: ignore[arg-type]


class Lemniscate(CurveTrajectory):
    """Figure-eight of the thesis (eqs 19-22): ``x = X0 + a sin(w t)``, ``y = Y0 + b sin(2 w t)``.

    One lap is ``2 pi / w``. Starts at the centre.

    Args:
        a_m: Half width along x, m.
        b_m: Half height along y, m.
        omega_rad_s: Angular frequency w, rad/s; or give ``peak_speed_m_s`` instead.
        peak_speed_m_s: Largest reference speed, m/s (sets w).
        center_xy_m: ``(X0, Y0)``, m.
        heading: Heading mode or a yaw function of time.
        yaw_rad: The fixed yaw, or the offset added to the tangent direction, rad.
        limits: Check the reference against these limits at construction (None: no check).
        fit_to_limits: Slow down to fit the limits instead of raising.
    """

    def __init__(
        self,
        a_m: float = 1.0,
        b_m: float = 0.5,
        *,
        omega_rad_s: float | None = None,
        peak_speed_m_s: float | None = None,
        center_xy_m: tuple[float, float] = (0.0, 0.0),
        heading: Heading = HeadingMode.FIXED,
        yaw_rad: float = 0.0,
        limits: TrajectoryLimits | None = None,
        fit_to_limits: bool = False,
    ) -> None:
        super().__init__("lemniscate", heading=heading, yaw_rad=yaw_rad)
        self.a_m = positive("a_m", a_m)
        self.b_m = positive("b_m", b_m)
        if omega_rad_s is None and peak_speed_m_s is None:
            peak_speed_m_s = 0.2
        u = np.linspace(0.0, 2.0 * np.pi, 200_001)
        factor = float(np.max(np.hypot(self.a_m * np.cos(u), 2.0 * self.b_m * np.cos(2.0 * u))))
        self.omega_rad_s = _omega(omega_rad_s, peak_speed_m_s, factor)
        self.center_xy_m = (float(center_xy_m[0]), float(center_xy_m[1]))
        apply_limits(self, limits, fit_to_limits=fit_to_limits)

    @property
    def _base_duration_s(self) -> float:
        return 2.0 * math.pi / self.omega_rad_s

    def _curve(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        w, a, b = self.omega_rad_s, self.a_m, self.b_m
        s1, c1 = np.sin(w * t_s), np.cos(w * t_s)
        s2, c2 = np.sin(2.0 * w * t_s), np.cos(2.0 * w * t_s)
        p = np.column_stack([self.center_xy_m[0] + a * s1, self.center_xy_m[1] + b * s2])
        v = np.column_stack([a * w * c1, 2.0 * b * w * c2])
        acc = np.column_stack([-a * w**2 * s1, -4.0 * b * w**2 * s2])
        jerk = np.column_stack([-a * w**3 * c1, -8.0 * b * w**3 * c2])
        return p, v, acc, jerk

    def _curve_at(self, t_s: float) -> tuple[Vec2, Vec2, Vec2, Vec2]:
        w, a, b = self.omega_rad_s, self.a_m, self.b_m
        s1, c1 = math.sin(w * t_s), math.cos(w * t_s)
        s2, c2 = math.sin(2.0 * w * t_s), math.cos(2.0 * w * t_s)
        p = (self.center_xy_m[0] + a * s1, self.center_xy_m[1] + b * s2)
        v = (a * w * c1, 2.0 * b * w * c2)
        acc = (-a * w**2 * s1, -4.0 * b * w**2 * s2)
        jerk = (-a * w**3 * c1, -8.0 * b * w**3 * c2)
        return p, v, acc, jerk


class Circle(CurveTrajectory):
    """Circle of the thesis (eqs 23-26): ``x = X0 + r sin(w t)``, ``y = Y0 + s r cos(w t)``.

    ``s = +1`` (clockwise, the thesis's equations) or ``-1`` (counter-clockwise). The default
    centre puts the start, ``(X0, Y0 + s r)``, at the origin.

    Args:
        radius_m: Radius r, m.
        omega_rad_s: Angular frequency, rad/s; or give ``peak_speed_m_s`` (= r w).
        peak_speed_m_s: Reference speed, m/s.
        center_xy_m: Centre, m; None for ``(0, -s r)``.
        clockwise: Direction of travel.
        heading: Heading mode or a yaw function of time.
        yaw_rad: The fixed yaw, or the offset added to the tangent direction, rad.
        limits: Check the reference against these limits at construction (None: no check).
        fit_to_limits: Slow down to fit the limits instead of raising.
    """

    def __init__(
        self,
        radius_m: float = 0.5,
        *,
        omega_rad_s: float | None = None,
        peak_speed_m_s: float | None = None,
        center_xy_m: tuple[float, float] | None = None,
        clockwise: bool = True,
        heading: Heading = HeadingMode.FIXED,
        yaw_rad: float = 0.0,
        limits: TrajectoryLimits | None = None,
        fit_to_limits: bool = False,
    ) -> None:
        super().__init__("circle", heading=heading, yaw_rad=yaw_rad)
        self.radius_m = positive("radius_m", radius_m)
        if omega_rad_s is None and peak_speed_m_s is None:
            peak_speed_m_s = 0.2
        self.omega_rad_s = _omega(omega_rad_s, peak_speed_m_s, self.radius_m)
        self._sign = 1.0 if clockwise else -1.0
        if center_xy_m is None:
            center_xy_m = (0.0, -self._sign * self.radius_m)
        self.center_xy_m = (float(center_xy_m[0]), float(center_xy_m[1]))
        apply_limits(self, limits, fit_to_limits=fit_to_limits)

    @property
    def _base_duration_s(self) -> float:
        return 2.0 * math.pi / self.omega_rad_s

    def _curve(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        w, r, s = self.omega_rad_s, self.radius_m, self._sign
        sn, cs = np.sin(w * t_s), np.cos(w * t_s)
        p = np.column_stack([self.center_xy_m[0] + r * sn, self.center_xy_m[1] + s * r * cs])
        v = np.column_stack([r * w * cs, -s * r * w * sn])
        acc = np.column_stack([-r * w**2 * sn, -s * r * w**2 * cs])
        jerk = np.column_stack([-r * w**3 * cs, s * r * w**3 * sn])
        return p, v, acc, jerk

    def _curve_at(self, t_s: float) -> tuple[Vec2, Vec2, Vec2, Vec2]:
        w, r, s = self.omega_rad_s, self.radius_m, self._sign
        sn, cs = math.sin(w * t_s), math.cos(w * t_s)
        p = (self.center_xy_m[0] + r * sn, self.center_xy_m[1] + s * r * cs)
        v = (r * w * cs, -s * r * w * sn)
        acc = (-r * w**2 * sn, -s * r * w**2 * cs)
        jerk = (-r * w**3 * cs, s * r * w**3 * sn)
        return p, v, acc, jerk


@dataclass(frozen=True)
class _RestToRest:
    """Smooth rest-to-rest motion over ``distance``: raised-cosine speed ramps, then cruise.

    The acceleration is continuous (zero at the ends of each ramp) and peaks at ``accel``.
    """

    distance: float
    speed: float
    accel: float

    @property
    def ramp_s(self) -> float:
        return math.pi * self.peak_speed / (2.0 * self.accel)

    @property
    def peak_speed(self) -> float:
        # Both ramps together cover speed * ramp_s = speed^2 pi / (2 accel).
        full_ramps = self.speed**2 * math.pi / (2.0 * self.accel)
        if self.distance >= full_ramps:
            return self.speed
        return math.sqrt(2.0 * self.accel * self.distance / math.pi)

    @property
    def duration_s(self) -> float:
        v, ta = self.peak_speed, self.ramp_s
        return 2.0 * ta + (self.distance - v * ta) / v

    def evaluate(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        v, ta, d, dur = self.peak_speed, self.ramp_s, self.distance, self.duration_s

        def ramp(u: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
            phase = np.pi * u / ta
            return (
                0.5 * v * (u - ta / np.pi * np.sin(phase)),
                0.5 * v * (1.0 - np.cos(phase)),
                0.5 * v * np.pi / ta * np.sin(phase),
            )

        s_up, v_up, a_up = ramp(np.clip(tau, 0.0, ta))
        s_dn, v_dn, a_dn = ramp(np.clip(dur - tau, 0.0, ta))
        cruise = 0.5 * v * ta + v * (tau - ta)
        s = np.where(tau < ta, s_up, np.where(tau > dur - ta, d - s_dn, cruise))
        sd = np.where(tau < ta, v_up, np.where(tau > dur - ta, v_dn, v))
        sdd = np.where(tau < ta, a_up, np.where(tau > dur - ta, -a_dn, 0.0))
        return s, sd, sdd

    def evaluate_at(self, tau: float) -> Vec3:
        """:meth:`evaluate` at one time: distance, speed and acceleration along the move."""
        v, ta, d, dur = self.peak_speed, self.ramp_s, self.distance, self.duration_s
        if tau < ta:
            return self._ramp_at(min(max(tau, 0.0), ta), v, ta)
        if tau > dur - ta:
            s_dn, v_dn, a_dn = self._ramp_at(min(max(dur - tau, 0.0), ta), v, ta)
            return d - s_dn, v_dn, -a_dn
        return 0.5 * v * ta + v * (tau - ta), v, 0.0

    @staticmethod
    def _ramp_at(u: float, v: float, ta: float) -> Vec3:
        phase = math.pi * u / ta
        return (
            0.5 * v * (u - ta / math.pi * math.sin(phase)),
            0.5 * v * (1.0 - math.cos(phase)),
            0.5 * v * math.pi / ta * math.sin(phase),
        )


@dataclass(frozen=True)
class _Segment:
    """A straight move (``dyaw = 0``) or a turn on the spot (``dxy = 0``), rest to rest."""

    start: tuple[float, float, float]
    direction: tuple[float, float, float]  # unit vector in (x, y, yaw) space
    profile: _RestToRest


class Square(Trajectory):
    """Square driven stop-and-go: each side is a rest-to-rest move at ``cruise_speed_m_s``.

    With the ``tangent`` heading the robot faces along each side and turns on the spot at every
    corner (and back to its start heading at the end, so a lap closes), within
    ``turn_rate_rad_s`` and ``turn_accel_rad_s2``. Corners, counter-clockwise by default, from
    the start ``origin_xy_m``: ``(0, 0), (s, 0), (s, s), (0, s)``.

    Args:
        side_m: Side length, m.
        cruise_speed_m_s: Top speed along a side, m/s.
        accel_m_s2: Peak acceleration along a side, m/s^2.
        turn_rate_rad_s: Top yaw rate of a corner turn, rad/s.
        turn_accel_rad_s2: Peak yaw acceleration of a corner turn, rad/s^2.
        origin_xy_m: First corner, m.
        counter_clockwise: Direction of travel.
        heading: Heading mode or a yaw function of time.
        yaw_rad: The fixed yaw, or the offset added to the direction of travel, rad.
        limits: Check the reference against these limits at construction (None: no check).
        fit_to_limits: Slow down to fit the limits instead of raising.
    """

    def __init__(
        self,
        side_m: float = 1.0,
        *,
        cruise_speed_m_s: float = 0.2,
        accel_m_s2: float = 0.25,
        turn_rate_rad_s: float = 1.0,
        turn_accel_rad_s2: float = 2.0,
        origin_xy_m: tuple[float, float] = (0.0, 0.0),
        counter_clockwise: bool = True,
        heading: Heading = HeadingMode.FIXED,
        yaw_rad: float = 0.0,
        limits: TrajectoryLimits | None = None,
        fit_to_limits: bool = False,
    ) -> None:
        mode, function = split_heading(heading)
        super().__init__("square", yaw_function=function)
        self.side_m = positive("side_m", side_m)
        self.heading_mode = mode
        line = _RestToRest(
            self.side_m,
            positive("cruise_speed_m_s", cruise_speed_m_s),
            positive("accel_m_s2", accel_m_s2),
        )
        turn = _RestToRest(
            math.pi / 2.0,
            positive("turn_rate_rad_s", turn_rate_rad_s),
            positive("turn_accel_rad_s2", turn_accel_rad_s2),
        )
        sign = 1.0 if counter_clockwise else -1.0
        x, y = float(origin_xy_m[0]), float(origin_xy_m[1])
        yaw = float(yaw_rad)
        segments: list[_Segment] = []
        for k in range(4):
            angle = sign * k * math.pi / 2.0
            c, s = math.cos(angle), math.sin(angle)
            if mode is HeadingMode.TANGENT and k > 0:
                segments.append(_Segment((x, y, yaw), (0.0, 0.0, sign), turn))
                yaw += sign * math.pi / 2.0
            segments.append(_Segment((x, y, yaw), (c, s, 0.0), line))
            x, y = x + c * self.side_m, y + s * self.side_m
        if mode is HeadingMode.TANGENT:
            segments.append(_Segment((x, y, yaw), (0.0, 0.0, sign), turn))
        self._segments = tuple(segments)
        self._starts = np.cumsum([0.0] + [seg.profile.duration_s for seg in segments])
        self._start_times_s = tuple(float(v) for v in self._starts)  # for the scalar path
        apply_limits(self, limits, fit_to_limits=fit_to_limits)

    @property
    def _base_duration_s(self) -> float:
        return float(self._starts[-1])

    def _evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        n = t_s.shape[0]
        pose, vel, acc = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        index = np.clip(
            np.searchsorted(self._starts, t_s, side="right") - 1, 0, len(self._segments) - 1
        )
        for i, seg in enumerate(self._segments):
            mask = index == i
            if not np.any(mask):
                continue
            s, sd, sdd = seg.profile.evaluate(t_s[mask] - self._starts[i])
            u = np.asarray(seg.direction)
            pose[mask] = np.asarray(seg.start) + s[:, None] * u
            vel[mask] = sd[:, None] * u
            acc[mask] = sdd[:, None] * u
        return pose, vel, acc

    def _evaluate_at(self, t_s: float) -> tuple[Vec3, Vec3, Vec3]:
        starts = self._start_times_s
        i = min(max(bisect.bisect_right(starts, t_s) - 1, 0), len(self._segments) - 1)
        seg = self._segments[i]
        s, sd, sdd = seg.profile.evaluate_at(t_s - starts[i])
        (x0, y0, yaw0), (ux, uy, uyaw) = seg.start, seg.direction
        pose = (x0 + s * ux, y0 + s * uy, yaw0 + s * uyaw)
        return pose, (sd * ux, sd * uy, sd * uyaw), (sdd * ux, sdd * uy, sdd * uyaw)
