"""Reference trajectories: desired pose, velocity and acceleration at any time, analytically.

Every trajectory answers :meth:`Trajectory.sample` for a scalar time or an array of times, with
world-frame pose ``(x, y, yaw)``, velocity ``(x_dot, y_dot, yaw_dot)`` and acceleration. Before
``t = 0`` and after :attr:`Trajectory.duration_s` the reference holds its first / last pose at rest.

Shapes: ``n`` in the thesis's equations is the time ``t``; the classes here are

* :class:`Lemniscate`: thesis eqs 19-22, ``x = X0 + a sin(w t)``, ``y = Y0 + b sin(2 w t)``;
* :class:`Circle`: thesis eqs 23-26, ``x = X0 + r sin(w t)``, ``y = Y0 + r cos(w t)`` (clockwise);
* :class:`Square`: stop-and-go along each side with a smooth (raised-cosine) speed profile, and in
  ``tangent`` heading mode a turn on the spot at each corner within the turn-rate limit;
* :class:`Waypoints`: a clamped cubic spline in time through points read from CSV or YAML.

Wrappers :class:`Laps` (repeat N laps) and :class:`SoftStart` (ramp the speed up from rest and down
to rest without changing the path) compose with any of them; :func:`make_trajectory` builds the
thesis's benchmark set from a name or a file path. Every trajectory can be checked against
:class:`TrajectoryLimits` at construction: an infeasible one is rejected with a message naming the
limit, the time and the excess, or (``fit_to_limits=True``) slowed down uniformly until it fits.

By default the curves start at the origin, so a robot that starts at the origin starts on them.
"""

from __future__ import annotations

import abc
import csv
import enum
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_description import DEFAULT_ROBOT
from mecanum_kinematics.frames import body_from_world, wrap_angle
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.odometry import Pose2D
from mecanum_trajectory.errors import (
    InfeasibleTrajectoryError,
    TrajectoryError,
    WaypointFileError,
)

FloatArray = NDArray[np.float64]
YawFunction = Callable[[FloatArray], FloatArray]
"""A heading as a function of time: array of t (s) -> array of yaw (rad), same shape."""


class HeadingMode(enum.Enum):
    """How the desired yaw is chosen along the path."""

    FIXED = "fixed"
    """Constant yaw (the Mecanum way: translate in any direction without turning)."""
    TANGENT = "tangent"
    """Face the direction of travel, as the thesis's robot did."""


Heading = Union[HeadingMode, YawFunction]  # noqa: UP007 (runtime alias, py3.10)


class TrajectorySample(NamedTuple):
    """Reference at one or several times.

    Attributes:
        t_s: Times, s; shape () or (N,).
        pose: ``(x, y, yaw)`` in m, m, rad (yaw wrapped to [-pi, pi)); shape (3,) or (N, 3).
        velocity: World-frame ``(x_dot, y_dot, yaw_dot)``, m/s and rad/s; same shape as pose.
        acceleration: World-frame second derivatives, m/s^2 and rad/s^2; same shape as pose.
    """

    t_s: FloatArray
    pose: FloatArray
    velocity: FloatArray
    acceleration: FloatArray

    @property
    def body_twist(self) -> FloatArray:
        """The desired velocity in the desired body frame ``(vx, vy, wz)``; shape as pose."""
        return body_from_world(self.velocity, self.pose[..., 2])


@dataclass(frozen=True)
class TrajectoryLimits:
    """Limits a reference must respect to be followable (defaults: the thesis's Table I).

    Attributes:
        max_linear_speed_m_s: Largest |(x_dot, y_dot)|.
        max_angular_speed_rad_s: Largest |yaw_dot|.
        max_linear_accel_m_s2: Largest |(x_ddot, y_ddot)|.
        max_angular_accel_rad_s2: Largest |yaw_ddot|.
        max_wheel_speed_rad_s: Largest |wheel speed| (checked only with ``geometry``).
        geometry: Robot geometry for the wheel-speed check, or None to skip it.
    """

    max_linear_speed_m_s: float = DEFAULT_ROBOT.limits.max_linear_speed_m_s
    max_angular_speed_rad_s: float = DEFAULT_ROBOT.limits.max_angular_speed_rad_s
    max_linear_accel_m_s2: float = 1.0
    max_angular_accel_rad_s2: float = 6.0
    max_wheel_speed_rad_s: float = DEFAULT_ROBOT.servo.velocity_limit_rad_s
    geometry: MecanumGeometry | None = None

    def __post_init__(self) -> None:
        for name in (
            "max_linear_speed_m_s",
            "max_angular_speed_rad_s",
            "max_linear_accel_m_s2",
            "max_angular_accel_rad_s2",
            "max_wheel_speed_rad_s",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0.0):  # also rejects NaN
                msg = f"TrajectoryLimits.{name} must be a number > 0, got {value!r}"
                raise TrajectoryError(msg)


@dataclass(frozen=True)
class LimitViolation:
    """The worst excess of one limit along a trajectory.

    Attributes:
        limit: Which limit (e.g. ``"linear speed"``).
        t_s: Time of the worst excess, s.
        value: The trajectory's value there.
        limit_value: The limit.
        unit: Unit of both.
        is_speed: True for a speed-type limit (scales as 1/k when slowed by k), False for an
            acceleration (scales as 1/k^2).
    """

    limit: str
    t_s: float
    value: float
    limit_value: float
    unit: str
    is_speed: bool

    @property
    def ratio(self) -> float:
        """Value / limit (> 1 for a violation)."""
        return self.value / self.limit_value

    @property
    def message(self) -> str:
        """One line: which limit, where and by how much."""
        return (
            f"{self.limit} {self.value:.4g} {self.unit} at t = {self.t_s:.3f} s exceeds the "
            f"limit {self.limit_value:.4g} {self.unit} by {100.0 * (self.ratio - 1.0):.1f} %"
        )


class Trajectory(abc.ABC):
    """A time-parameterised reference pose; subclasses implement :meth:`_evaluate`.

    Attributes:
        name: Short name used in logs and status messages.
    """

    name: str

    def __init__(self, name: str, *, yaw_function: YawFunction | None = None) -> None:
        self.name = name
        self._yaw_function = yaw_function
        self._time_scale = 1.0

    @property
    @abc.abstractmethod
    def _base_duration_s(self) -> float:
        """Duration before any slow-down by :meth:`_finish`, s."""

    @abc.abstractmethod
    def _evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Pose (yaw may be unwrapped), velocity, acceleration, each (N, 3), for t in [0, D]."""

    @property
    def duration_s(self) -> float:
        """Time from start to end of the reference, s."""
        return self._time_scale * self._base_duration_s

    @property
    def time_scale(self) -> float:
        """Slow-down factor applied by ``fit_to_limits`` (1: as specified)."""
        return self._time_scale

    def sample(self, t_s: ArrayLike) -> TrajectorySample:
        """The reference at time(s) ``t_s`` (s since the start); vectorised.

        Args:
            t_s: A time or an array of times, s.

        Returns:
            Pose, velocity and acceleration; shapes (3,) for a scalar time, else t.shape + (3,).

        Raises:
            ValueError: A time is not finite.
        """
        t = np.asarray(t_s, dtype=np.float64)
        flat = t.reshape(-1)
        if not np.all(np.isfinite(flat)):
            msg = f"trajectory '{self.name}': sample times must be finite"
            raise ValueError(msg)
        k = self._time_scale
        inner = np.clip(flat / k, 0.0, self._base_duration_s)
        pose, vel, acc = self._evaluate(inner)
        vel = vel / k
        acc = acc / (k * k)
        if self._yaw_function is not None:
            pose[:, 2], vel[:, 2], acc[:, 2] = _yaw_and_derivatives(self._yaw_function, flat)
        outside = (flat < 0.0) | (flat > self.duration_s)
        vel[outside] = 0.0
        acc[outside] = 0.0
        pose[:, 2] = wrap_angle(pose[:, 2])
        shape = (*t.shape, 3)
        return TrajectorySample(t, pose.reshape(shape), vel.reshape(shape), acc.reshape(shape))

    def start_pose(self) -> Pose2D:
        """Pose at t = 0."""
        x, y, yaw = (float(v) for v in self.sample(0.0).pose)
        return Pose2D(x, y, yaw)

    def end_pose(self) -> Pose2D:
        """Pose at the end."""
        x, y, yaw = (float(v) for v in self.sample(self.duration_s).pose)
        return Pose2D(x, y, yaw)

    def path(self, *, step_s: float = 0.02) -> TrajectorySample:
        """The whole reference sampled every ``step_s`` seconds (end included)."""
        n = max(2, math.ceil(self.duration_s / step_s) + 1)
        return self.sample(np.linspace(0.0, self.duration_s, n))

    def _finish(self, limits: TrajectoryLimits | None, fit_to_limits: bool) -> None:
        """Check the limits at the end of ``__init__``: reject, or slow down to fit."""
        if limits is None:
            return
        violations = check_feasibility(self, limits)
        if not violations:
            return
        if not fit_to_limits:
            worst = max(violations, key=lambda v: v.ratio)
            others = "; ".join(v.message for v in violations if v is not worst)
            msg = (
                f"trajectory '{self.name}' cannot be followed within the limits: {worst.message}"
                + (f" (also: {others})" if others else "")
                + "; slow it down or pass fit_to_limits=True"
            )
            raise InfeasibleTrajectoryError(msg)
        factor = max(v.ratio if v.is_speed else math.sqrt(v.ratio) for v in violations)
        # A hair over the exact factor so that rounding cannot leave a sample on the limit.
        self._time_scale *= factor * 1.001
        left = check_feasibility(self, limits)
        if left:  # pragma: no cover (uniform slow-down always fits speed and accel limits)
            msg = f"trajectory '{self.name}': could not fit the limits: {left[0].message}"
            raise InfeasibleTrajectoryError(msg)


def check_feasibility(
    trajectory: Trajectory, limits: TrajectoryLimits, *, step_s: float = 0.005
) -> list[LimitViolation]:
    """Every limit the trajectory exceeds, each with its worst point.

    Args:
        trajectory: The reference to check.
        limits: The limits.
        step_s: Sampling step, s (the analytic curves are smooth; 5 ms resolves every peak).

    Returns:
        One :class:`LimitViolation` per exceeded limit; empty when the reference is feasible.
    """
    s = trajectory.path(step_s=step_s)
    checks: list[tuple[str, FloatArray, float, str, bool]] = [
        ("linear speed", np.hypot(s.velocity[:, 0], s.velocity[:, 1]),
         limits.max_linear_speed_m_s, "m/s", True),
        ("angular speed", np.abs(s.velocity[:, 2]), limits.max_angular_speed_rad_s, "rad/s", True),
        ("linear acceleration", np.hypot(s.acceleration[:, 0], s.acceleration[:, 1]),
         limits.max_linear_accel_m_s2, "m/s^2", False),
        ("angular acceleration", np.abs(s.acceleration[:, 2]),
         limits.max_angular_accel_rad_s2, "rad/s^2", False),
    ]  # fmt: skip
    if limits.geometry is not None:
        wheels = limits.geometry.wheel_speeds_from_twist(s.body_twist)
        checks.append(
            ("wheel speed", np.max(np.abs(wheels), axis=1), limits.max_wheel_speed_rad_s,
             "rad/s", True)
        )  # fmt: skip
    out: list[LimitViolation] = []
    for name, values, limit, unit, is_speed in checks:
        i = int(np.argmax(values))
        # A relative tolerance so that a curve designed to touch a limit is not rejected.
        if values[i] > limit * (1.0 + 1e-9):
            out.append(
                LimitViolation(name, float(s.t_s[i]), float(values[i]), limit, unit, is_speed)
            )
    return out


def _yaw_and_derivatives(
    function: YawFunction, t_s: FloatArray, h: float = 1e-3
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Yaw and its first two derivatives by central differences (the function may wrap)."""
    y0 = np.asarray(function(t_s), dtype=np.float64)
    dp = wrap_angle(np.asarray(function(t_s + h), dtype=np.float64) - y0)
    dm = wrap_angle(y0 - np.asarray(function(t_s - h), dtype=np.float64))
    return y0, (dp + dm) / (2.0 * h), (dp - dm) / (h * h)


def _split_heading(heading: Heading) -> tuple[HeadingMode, YawFunction | None]:
    if isinstance(heading, HeadingMode):
        return heading, None
    if callable(heading):
        return HeadingMode.FIXED, heading
    msg = f"heading must be a HeadingMode or a function of time, got {heading!r}"
    raise TrajectoryError(msg)


def _tangent_heading(
    v: FloatArray, a: FloatArray, j: FloatArray, yaw_offset_rad: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Yaw along the direction of travel and its derivatives, from (N, 2) v, a and jerk.

    Where the speed is ~0 (a start from rest) the direction of the acceleration is used and the
    rates are taken as 0.
    """
    speed2 = np.sum(v * v, axis=1)
    moving = speed2 > 1e-18
    direction = np.where(moving[:, None], v, a)
    yaw = np.arctan2(direction[:, 1], direction[:, 0]) + yaw_offset_rad
    safe = np.where(moving, speed2, 1.0)
    cross_va = v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0]
    cross_vj = v[:, 0] * j[:, 1] - v[:, 1] * j[:, 0]
    dot_va = np.sum(v * a, axis=1)
    rate = np.where(moving, cross_va / safe, 0.0)
    accel = np.where(moving, (cross_vj * safe - cross_va * 2.0 * dot_va) / (safe * safe), 0.0)
    return yaw, rate, accel


class CurveTrajectory(Trajectory):
    """A smooth planar curve p(t) with its derivatives; the heading follows the mode."""

    def __init__(
        self,
        name: str,
        *,
        heading: Heading = HeadingMode.FIXED,
        yaw_rad: float = 0.0,
    ) -> None:
        mode, function = _split_heading(heading)
        super().__init__(name, yaw_function=function)
        self.heading_mode = mode
        self.yaw_rad = float(yaw_rad)

    @abc.abstractmethod
    def _curve(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Position, velocity, acceleration and jerk, each (N, 2)."""

    def _evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        p, v, a, j = self._curve(t_s)
        n = t_s.shape[0]
        pose, vel, acc = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        pose[:, :2], vel[:, :2], acc[:, :2] = p, v, a
        if self.heading_mode is HeadingMode.TANGENT:
            pose[:, 2], vel[:, 2], acc[:, 2] = _tangent_heading(v, a, j, self.yaw_rad)
        else:
            pose[:, 2], vel[:, 2], acc[:, 2] = self.yaw_rad, 0.0, 0.0
        return pose, vel, acc


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0.0:
        msg = f"{name} must be a number > 0, got {value!r}"
        raise TrajectoryError(msg)
    if not math.isfinite(value):
        msg = f"{name} must be finite, got {value!r}"
        raise TrajectoryError(msg)
    return float(value)


def _omega(
    omega_rad_s: float | None, peak_speed_m_s: float | None, speed_per_omega: float
) -> float:
    """Angular frequency from either itself or the peak speed (speed = omega * factor)."""
    if (omega_rad_s is None) == (peak_speed_m_s is None):
        msg = "give exactly one of omega_rad_s and peak_speed_m_s"
        raise TrajectoryError(msg)
    if omega_rad_s is not None:
        return _positive("omega_rad_s", omega_rad_s)
    return _positive("peak_speed_m_s", peak_speed_m_s) / speed_per_omega  # type: ignore[arg-type]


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
        self.a_m = _positive("a_m", a_m)
        self.b_m = _positive("b_m", b_m)
        if omega_rad_s is None and peak_speed_m_s is None:
            peak_speed_m_s = 0.2
        u = np.linspace(0.0, 2.0 * np.pi, 200_001)
        factor = float(np.max(np.hypot(self.a_m * np.cos(u), 2.0 * self.b_m * np.cos(2.0 * u))))
        self.omega_rad_s = _omega(omega_rad_s, peak_speed_m_s, factor)
        self.center_xy_m = (float(center_xy_m[0]), float(center_xy_m[1]))
        self._finish(limits, fit_to_limits)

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
        self.radius_m = _positive("radius_m", radius_m)
        if omega_rad_s is None and peak_speed_m_s is None:
            peak_speed_m_s = 0.2
        self.omega_rad_s = _omega(omega_rad_s, peak_speed_m_s, self.radius_m)
        self._sign = 1.0 if clockwise else -1.0
        if center_xy_m is None:
            center_xy_m = (0.0, -self._sign * self.radius_m)
        self.center_xy_m = (float(center_xy_m[0]), float(center_xy_m[1]))
        self._finish(limits, fit_to_limits)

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
        mode, function = _split_heading(heading)
        super().__init__("square", yaw_function=function)
        self.side_m = _positive("side_m", side_m)
        self.heading_mode = mode
        line = _RestToRest(
            self.side_m,
            _positive("cruise_speed_m_s", cruise_speed_m_s),
            _positive("accel_m_s2", accel_m_s2),
        )
        turn = _RestToRest(
            math.pi / 2.0,
            _positive("turn_rate_rad_s", turn_rate_rad_s),
            _positive("turn_accel_rad_s2", turn_accel_rad_s2),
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
        self._finish(limits, fit_to_limits)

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
        mode, function = _split_heading(heading)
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
            dt = chord / _positive("cruise_speed_m_s", cruise_speed_m_s)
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
        self._finish(limits, fit_to_limits)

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
            pose[:, 2], vel[:, 2], acc[:, 2] = _tangent_heading(
                v[:, :2], a[:, :2], j[:, :2], self.yaw_rad
            )
        else:
            pose[:, 2], vel[:, 2], acc[:, 2] = self.yaw_rad, 0.0, 0.0
        return pose, vel, acc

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


class Laps(Trajectory):
    """``laps`` repetitions of a closed trajectory (one that ends where it starts).

    Raises:
        TrajectoryError: ``laps`` < 1, or the trajectory does not end at its start pose.
    """

    def __init__(self, inner: Trajectory, laps: int) -> None:
        if isinstance(laps, bool) or not isinstance(laps, int) or laps < 1:
            msg = f"laps must be an integer >= 1, got {laps!r}"
            raise TrajectoryError(msg)
        super().__init__(inner.name)
        if laps > 1:
            start, end = inner.start_pose(), inner.end_pose()
            gap = math.hypot(end.x - start.x, end.y - start.y)
            turn = abs(float(wrap_angle(end.yaw - start.yaw)))
            if gap > 1e-6 or turn > 1e-6:
                msg = (
                    f"trajectory '{inner.name}' does not end where it starts "
                    f"(gap {gap:.4g} m, {turn:.4g} rad), so it cannot repeat {laps} laps"
                )
                raise TrajectoryError(msg)
        self.inner = inner
        self.laps = laps

    @property
    def lap_duration_s(self) -> float:
        """Duration of one lap, s."""
        return self.inner.duration_s

    @property
    def _base_duration_s(self) -> float:
        return self.laps * self.inner.duration_s

    def _evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        d = self.inner.duration_s
        local = np.where(t_s >= self._base_duration_s, d, np.mod(t_s, d))
        s = self.inner.sample(local)
        return s.pose.copy(), s.velocity.copy(), s.acceleration.copy()


class SoftStart(Trajectory):
    """The same path, with the speed ramped up from rest and down to rest over ``ramp_s``.

    Time is warped: ``tau(t)`` has a smoothstep rate ``tau' = 3u^2 - 2u^3`` over each ramp, so the
    reference starts and ends at rest with continuous acceleration, and the whole path is still
    covered. The duration grows by ``ramp_s``. This makes the thesis's curves (which start at full
    speed) feasible for a robot at rest.
    """

    def __init__(self, inner: Trajectory, ramp_s: float) -> None:
        super().__init__(inner.name)
        self.ramp_s = _positive("ramp_s", ramp_s)
        if inner.duration_s < self.ramp_s:
            msg = (
                f"trajectory '{inner.name}' ({inner.duration_s:.3g} s) is shorter than its "
                f"ramp ({self.ramp_s:.3g} s)"
            )
            raise TrajectoryError(msg)
        self.inner = inner

    @property
    def _base_duration_s(self) -> float:
        return self.inner.duration_s + self.ramp_s

    def warp(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``tau(t)``, ``tau'(t)``, ``tau''(t)`` for t in [0, duration]."""
        r, total, d = self.ramp_s, self._base_duration_s, self.inner.duration_s
        u_up = np.clip(t_s / r, 0.0, 1.0)
        u_dn = np.clip((total - t_s) / r, 0.0, 1.0)
        up = t_s < r
        down = t_s > total - r
        tau = np.where(
            up,
            r * (u_up**3 - 0.5 * u_up**4),
            np.where(down, d - r * (u_dn**3 - 0.5 * u_dn**4), t_s - 0.5 * r),
        )
        rate = np.where(
            up, 3 * u_up**2 - 2 * u_up**3, np.where(down, 3 * u_dn**2 - 2 * u_dn**3, 1.0)
        )
        rate_dot = np.where(
            up, 6 * u_up * (1 - u_up) / r, np.where(down, -6 * u_dn * (1 - u_dn) / r, 0.0)
        )
        return tau, rate, rate_dot

    def _evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        tau, rate, rate_dot = self.warp(t_s)
        s = self.inner.sample(tau)
        vel = s.velocity * rate[:, None]
        acc = s.acceleration * (rate * rate)[:, None] + s.velocity * rate_dot[:, None]
        return s.pose.copy(), vel, acc


class Transformed(Trajectory):
    """A trajectory moved rigidly: rotated by ``offset.yaw``, then shifted by the offset."""

    def __init__(self, inner: Trajectory, offset: Pose2D) -> None:
        super().__init__(inner.name)
        self.inner = inner
        self.offset = Pose2D(float(offset.x), float(offset.y), float(offset.yaw))

    @classmethod
    def starting_at(cls, inner: Trajectory, pose: Pose2D) -> Transformed:
        """Move ``inner`` so that its start pose becomes ``pose``."""
        s = inner.start_pose()
        yaw = pose.yaw - s.yaw
        c, sn = math.cos(yaw), math.sin(yaw)
        x = pose.x - (c * s.x - sn * s.y)
        y = pose.y - (sn * s.x + c * s.y)
        return cls(inner, Pose2D(x, y, yaw))

    @property
    def _base_duration_s(self) -> float:
        return self.inner.duration_s

    def _evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        s = self.inner.sample(t_s)
        c, sn = math.cos(self.offset.yaw), math.sin(self.offset.yaw)
        rot = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
        pose = s.pose @ rot.T + np.array([self.offset.x, self.offset.y, self.offset.yaw])
        return pose, s.velocity @ rot.T, s.acceleration @ rot.T


TRAJECTORY_NAMES: tuple[str, ...] = ("lemniscate", "circle", "square", "excitation")
"""Built-in trajectories :func:`make_trajectory` knows by name (or give a .csv/.yaml path)."""


def make_trajectory(
    name_or_path: str | Path,
    *,
    heading: Heading | str = HeadingMode.FIXED,
    yaw_rad: float = 0.0,
    laps: int = 1,
    peak_speed_m_s: float = 0.2,
    lemniscate_a_m: float = 1.0,
    lemniscate_b_m: float = 0.5,
    circle_radius_m: float = 0.5,
    clockwise: bool = True,
    square_side_m: float = 1.0,
    accel_m_s2: float = 0.25,
    turn_rate_rad_s: float = 1.0,
    ramp_s: float = 2.0,
    limits: TrajectoryLimits | None = None,
    fit_to_limits: bool = False,
) -> Trajectory:
    """Build a trajectory by name, defaulting to the thesis's benchmark set.

    Defaults: lemniscate a = 1.0 m, b = 0.5 m; circle r = 0.5 m; square side 1.0 m; one lap; peak
    reference speed 0.2 m/s (inside the thesis's V_max = 0.22 m/s). The lemniscate and the circle
    get a :class:`SoftStart` ramp of ``ramp_s`` (0 for none) at the start and end of all laps;
    the square and waypoints start and stop at rest by construction.

    Args:
        name_or_path: ``lemniscate``, ``circle``, ``square``, or a ``.csv`` / ``.yaml`` file.
        heading: ``fixed``, ``tangent`` (or the :class:`HeadingMode`), or a yaw function.
        yaw_rad: The fixed yaw, or the offset added to the direction of travel, rad.
        laps: Number of laps (>= 1).
        peak_speed_m_s: Largest reference speed (cruise speed of the square / waypoints), m/s.
        lemniscate_a_m: Lemniscate half width, m.
        lemniscate_b_m: Lemniscate half height, m.
        circle_radius_m: Circle radius, m.
        clockwise: Circle direction (the thesis's equations run clockwise).
        square_side_m: Square side, m.
        accel_m_s2: Peak acceleration of the square's sides, m/s^2.
        turn_rate_rad_s: Top yaw rate of the square's corner turns (tangent heading), rad/s.
        ramp_s: Soft start/stop ramp of the lemniscate and circle, s.
        limits: Limits to check the result against (None: the thesis's Table I).
        fit_to_limits: Slow the trajectory down to fit instead of raising.

    Raises:
        TrajectoryError: Unknown name, bad parameter, or (with ``InfeasibleTrajectoryError``) a
            reference outside the limits.
    """
    if isinstance(heading, str):
        try:
            heading = HeadingMode(heading.strip().lower())
        except ValueError:
            allowed = ", ".join(m.value for m in HeadingMode)
            msg = f"unknown heading mode {heading!r}; allowed: {allowed}"
            raise TrajectoryError(msg) from None
    limits = limits if limits is not None else TrajectoryLimits()
    text = str(name_or_path).strip()
    key = text.lower()
    base: Trajectory
    if key == "lemniscate":
        base = Lemniscate(
            lemniscate_a_m, lemniscate_b_m, peak_speed_m_s=peak_speed_m_s, heading=heading,
            yaw_rad=yaw_rad,
        )  # fmt: skip
    elif key == "circle":
        base = Circle(
            circle_radius_m, peak_speed_m_s=peak_speed_m_s, clockwise=clockwise,
            heading=heading, yaw_rad=yaw_rad,
        )  # fmt: skip
    elif key == "square":
        base = Square(
            square_side_m, cruise_speed_m_s=peak_speed_m_s, accel_m_s2=accel_m_s2,
            turn_rate_rad_s=turn_rate_rad_s, heading=heading, yaw_rad=yaw_rad,
        )  # fmt: skip
    elif key == "excitation":
        from mecanum_trajectory.excitation import Excitation  # noqa: PLC0415 (imports this)

        base = Excitation()
    elif Path(text).suffix.lower() in (".csv", ".yaml", ".yml"):
        base = Waypoints.from_file(
            text, cruise_speed_m_s=peak_speed_m_s, heading=heading, yaw_rad=yaw_rad
        )
    else:
        msg = (
            f"unknown trajectory {text!r}; use one of {', '.join(TRAJECTORY_NAMES)} "
            "or a waypoint file (.csv, .yaml)"
        )
        raise TrajectoryError(msg)

    def repeated(n: int) -> Trajectory:
        traj: Trajectory = Laps(base, n) if n != 1 else base
        if key in ("lemniscate", "circle") and ramp_s > 0.0:
            traj = SoftStart(traj, ramp_s)
        return traj

    # Two laps show every peak that N laps have (the ramps, a lap boundary), so check those and
    # slow the N-lap trajectory by the same factor: uniform slow-down commutes with repetition.
    proxy = repeated(min(laps, 2))
    proxy._finish(limits, fit_to_limits)
    traj = repeated(laps)
    traj._time_scale = proxy.time_scale
    return traj


def lap_count(trajectory: Trajectory) -> int:
    """Number of laps of a trajectory built from :class:`Laps` (1 if it has no Laps inside)."""
    inner: Trajectory = trajectory
    while isinstance(inner, (SoftStart, Transformed)):
        inner = inner.inner
    return inner.laps if isinstance(inner, Laps) else 1
