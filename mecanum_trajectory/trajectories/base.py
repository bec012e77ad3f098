"""Trajectory base types: the sample, the heading modes and the abstract :class:`Trajectory`.

Every trajectory answers :meth:`Trajectory.sample` for a scalar time or an array of times, with
world-frame pose ``(x, y, yaw)``, velocity ``(x_dot, y_dot, yaw_dot)`` and acceleration. Before
``t = 0`` and after :attr:`Trajectory.duration_s` the reference holds its first / last pose at rest.
Also here: the heading helpers shared by the shapes and the waypoint spline.

A controller samples one time per call, where numpy's overhead on 3-element arrays costs more than
the arithmetic: :meth:`Trajectory.sample_at` is that scalar path, in plain floats and ``math``
(subclasses implement :meth:`Trajectory._evaluate_at` beside the vectorised ``_evaluate``, with
the same formulas in the same order, so both paths agree to rounding).
"""

from __future__ import annotations

import abc
import enum
import math
from collections.abc import Callable
from typing import NamedTuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_kinematics.frames import body_from_world, wrap_angle, wrap_angle_of
from mecanum_kinematics.odometry import Pose2D
from mecanum_trajectory.errors import TrajectoryError

FloatArray = NDArray[np.float64]
YawFunction = Callable[[FloatArray], FloatArray]
"""A heading as a function of time: array of t (s) -> array of yaw (rad), same shape."""
Vec2 = tuple[float, float]
"""Two plain floats, e.g. ``(x, y)`` in m (the scalar path's planar vector)."""
Vec3 = tuple[float, float, float]
"""Three plain floats, e.g. ``(x, y, yaw)`` in m, m, rad (the scalar path's vector)."""


def body_from_world_at(velocity_world: Vec3, yaw_rad: float) -> Vec3:
    """``frames.body_from_world`` for one velocity ``(x_dot, y_dot, yaw_dot)``, in floats."""
    x_dot, y_dot, yaw_dot = velocity_world
    c, s = math.cos(-yaw_rad), math.sin(-yaw_rad)
    return (c * x_dot - s * y_dot, s * x_dot + c * y_dot, yaw_dot)


def _vec3(values: FloatArray) -> Vec3:
    return (float(values[0]), float(values[1]), float(values[2]))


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
        if self.pose.ndim == 1:  # one time: floats beat numpy's overhead on three values
            return np.array(body_from_world_at(_vec3(self.velocity), float(self.pose[2])))
        return body_from_world(self.velocity, self.pose[..., 2])


class PointSample(NamedTuple):
    """The reference at one time in plain floats (:meth:`Trajectory.sample_at`).

    Attributes:
        t_s: Time, s.
        pose: ``(x, y, yaw)`` in m, m, rad (yaw wrapped to [-pi, pi)).
        velocity: World-frame ``(x_dot, y_dot, yaw_dot)``, m/s and rad/s.
        acceleration: World-frame second derivatives, m/s^2 and rad/s^2.
    """

    t_s: float
    pose: Vec3
    velocity: Vec3
    acceleration: Vec3

    @property
    def body_twist(self) -> Vec3:
        """The desired velocity in the desired body frame ``(vx, vy, wz)``."""
        return body_from_world_at(self.velocity, self.pose[2])

    def as_sample(self) -> TrajectorySample:
        """The same reference as :meth:`Trajectory.sample` gives for a scalar time (arrays)."""
        return TrajectorySample(
            np.asarray(self.t_s, dtype=np.float64),
            np.array(self.pose),
            np.array(self.velocity),
            np.array(self.acceleration),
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

    def _evaluate_at(self, t_s: float) -> tuple[Vec3, Vec3, Vec3]:
        """:meth:`_evaluate` at one time, in floats (override it with scalar code for speed)."""
        pose, vel, acc = self._evaluate(np.array([t_s]))
        return _vec3(pose[0]), _vec3(vel[0]), _vec3(acc[0])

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
        if t.ndim == 0:
            return self.sample_at(float(t)).as_sample()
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
            pose[:, 2], vel[:, 2], acc[:, 2] = yaw_and_derivatives(self._yaw_function, flat)
        outside = (flat < 0.0) | (flat > self.duration_s)
        vel[outside] = 0.0
        acc[outside] = 0.0
        pose[:, 2] = wrap_angle(pose[:, 2])
        shape = (*t.shape, 3)
        return TrajectorySample(t, pose.reshape(shape), vel.reshape(shape), acc.reshape(shape))

    def sample_at(self, t_s: float) -> PointSample:
        """The reference at one time, in plain floats: :meth:`sample`'s scalar fast path.

        Args:
            t_s: Time since the start, s.

        Raises:
            ValueError: The time is not finite.
        """
        if not math.isfinite(t_s):
            msg = f"trajectory '{self.name}': sample times must be finite"
            raise ValueError(msg)
        pose, velocity, acceleration = self._point_at(t_s)
        return PointSample(t_s, pose, velocity, acceleration)

    def _point_at(self, t_s: float) -> tuple[Vec3, Vec3, Vec3]:
        """:meth:`sample_at` as plain tuples, unchecked: what a wrapper asks its inner one."""
        k, base_s = self._time_scale, self._base_duration_s
        (x, y, yaw), vel, acc = self._evaluate_at(min(max(t_s / k, 0.0), base_s))
        if k != 1.0:  # (a division by 1 changes nothing: skipped on the common path)
            kk = k * k
            vel = (vel[0] / k, vel[1] / k, vel[2] / k)
            acc = (acc[0] / kk, acc[1] / kk, acc[2] / kk)
        if self._yaw_function is not None:
            yaws = yaw_and_derivatives(self._yaw_function, np.array([t_s]))
            yaw = float(yaws[0][0])
            vel = (vel[0], vel[1], float(yaws[1][0]))
            acc = (acc[0], acc[1], float(yaws[2][0]))
        if t_s < 0.0 or t_s > k * base_s:  # outside [0, duration_s]: at rest
            vel = acc = (0.0, 0.0, 0.0)
        return (x, y, wrap_angle_of(yaw)), vel, acc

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

    def scale_time(self, factor: float) -> None:
        """Slow the reference down uniformly by ``factor`` (> 1: slower); used by the fitting.

        Raises:
            ValueError: ``factor`` is not a finite number > 0.
        """
        if not (math.isfinite(factor) and factor > 0.0):
            msg = f"trajectory '{self.name}': time scale must be finite and > 0, got {factor!r}"
            raise ValueError(msg)
        self._time_scale *= factor


def yaw_and_derivatives(
    function: YawFunction, t_s: FloatArray, h: float = 1e-3
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Yaw and its first two derivatives by central differences (the function may wrap)."""
    y0 = np.asarray(function(t_s), dtype=np.float64)
    dp = wrap_angle(np.asarray(function(t_s + h), dtype=np.float64) - y0)
    dm = wrap_angle(y0 - np.asarray(function(t_s - h), dtype=np.float64))
    return y0, (dp + dm) / (2.0 * h), (dp - dm) / (h * h)


def split_heading(heading: Heading) -> tuple[HeadingMode, YawFunction | None]:
    """A heading as (mode, yaw function or None).

    Raises:
        TrajectoryError: Neither a :class:`HeadingMode` nor a function of time.
    """
    if isinstance(heading, HeadingMode):
        return heading, None
    if callable(heading):
        return HeadingMode.FIXED, heading
    msg = f"heading must be a HeadingMode or a function of time, got {heading!r}"
    raise TrajectoryError(msg)


def tangent_heading(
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


def tangent_heading_at(v: Vec2, a: Vec2, j: Vec2, yaw_offset_rad: float) -> Vec3:
    """:func:`tangent_heading` at one time: yaw, rate and acceleration from v, a and jerk."""
    speed2 = v[0] * v[0] + v[1] * v[1]
    if speed2 <= 1e-18:
        return math.atan2(a[1], a[0]) + yaw_offset_rad, 0.0, 0.0
    cross_va = v[0] * a[1] - v[1] * a[0]
    cross_vj = v[0] * j[1] - v[1] * j[0]
    dot_va = v[0] * a[0] + v[1] * a[1]
    accel = (cross_vj * speed2 - cross_va * 2.0 * dot_va) / (speed2 * speed2)
    return math.atan2(v[1], v[0]) + yaw_offset_rad, cross_va / speed2, accel


class CurveTrajectory(Trajectory):
    """A smooth planar curve p(t) with its derivatives; the heading follows the mode."""

    def __init__(
        self,
        name: str,
        *,
        heading: Heading = HeadingMode.FIXED,
        yaw_rad: float = 0.0,
    ) -> None:
        mode, function = split_heading(heading)
        super().__init__(name, yaw_function=function)
        self.heading_mode = mode
        self.yaw_rad = float(yaw_rad)

    @abc.abstractmethod
    def _curve(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Position, velocity, acceleration and jerk, each (N, 2)."""

    def _curve_at(self, t_s: float) -> tuple[Vec2, Vec2, Vec2, Vec2]:
        """:meth:`_curve` at one time, in floats (override it with scalar code for speed)."""
        p, v, a, j = self._curve(np.array([t_s]))
        return (
            (float(p[0, 0]), float(p[0, 1])),
            (float(v[0, 0]), float(v[0, 1])),
            (float(a[0, 0]), float(a[0, 1])),
            (float(j[0, 0]), float(j[0, 1])),
        )

    def _evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        p, v, a, j = self._curve(t_s)
        n = t_s.shape[0]
        pose, vel, acc = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        pose[:, :2], vel[:, :2], acc[:, :2] = p, v, a
        if self.heading_mode is HeadingMode.TANGENT:
            pose[:, 2], vel[:, 2], acc[:, 2] = tangent_heading(v, a, j, self.yaw_rad)
        else:
            pose[:, 2], vel[:, 2], acc[:, 2] = self.yaw_rad, 0.0, 0.0
        return pose, vel, acc

    def _evaluate_at(self, t_s: float) -> tuple[Vec3, Vec3, Vec3]:
        p, v, a, j = self._curve_at(t_s)
        if self.heading_mode is HeadingMode.TANGENT:
            yaw, rate, accel = tangent_heading_at(v, a, j, self.yaw_rad)
        else:
            yaw, rate, accel = self.yaw_rad, 0.0, 0.0
        return (p[0], p[1], yaw), (v[0], v[1], rate), (a[0], a[1], accel)


def positive(name: str, value: float) -> float:
    """``value`` as a float, checked finite and > 0.

    Raises:
        TrajectoryError: Not a number, not finite or not > 0 (the message names ``name``).
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0.0:
        msg = f"{name} must be a number > 0, got {value!r}"
        raise TrajectoryError(msg)
    if not math.isfinite(value):
        msg = f"{name} must be finite, got {value!r}"
        raise TrajectoryError(msg)
    return float(value)
