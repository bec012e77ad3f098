"""Wheel odometry: wheel encoder positions -> planar pose, twist and covariance.

The odometry integrates wheel *position* increments, not velocities, so no encoder count is lost
between samples whatever the sample rate. Over one sample the body twist is taken as constant
and the pose is advanced along the exact arc (a constant twist traces a circular arc), not by an
Euler step, so a robot driving a circle at any rate closes the circle.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_kinematics.frames import wrap_angle
from mecanum_kinematics.geometry import MecanumGeometry

FloatArray = NDArray[np.float64]


class OdometryUpdate(enum.Enum):
    """What :meth:`WheelOdometry.update` did with a sample."""

    INITIALIZED = "initialized"
    """First sample (or first after a reset or a skip): taken as the baseline, pose unchanged."""
    UPDATED = "updated"
    """Pose advanced."""
    SKIPPED_TIME_NOT_INCREASING = "time did not increase"
    """Stamp equal to or older than the previous one; the sample became the new baseline."""
    SKIPPED_POSITION_JUMP = "wheel position jump"
    """A wheel moved further than ``max_wheel_speed * dt`` allows (encoder wrap, reboot)."""
    SKIPPED_NON_FINITE = "non-finite wheel position"
    """A wheel position was NaN or infinite; the sample was ignored."""


@dataclass(frozen=True)
class OdometryNoise:
    """Growth of the odometry's uncertainty with travelled distance (a random-walk model).

    Attributes:
        translation_var_per_m: Variance of the along- and cross-track displacement error added
            per metre travelled, m^2/m.
        yaw_var_per_rad: Variance of the heading error added per radian turned, rad^2/rad.
        yaw_var_per_m: Variance of the heading error added per metre travelled, rad^2/m
            (wheel slip while translating also turns the robot).
        twist_var: Variance of each twist component (vx, vy, wz), (m/s)^2 and (rad/s)^2.
    """

    translation_var_per_m: float = 1e-4
    yaw_var_per_rad: float = 1e-3
    yaw_var_per_m: float = 1e-4
    twist_var: float = 1e-4


class Pose2D(NamedTuple):
    """Planar pose: position in m, heading in rad. Unpacks as ``x, y, yaw = pose``."""

    x: float
    y: float
    yaw: float

    def as_array(self) -> FloatArray:
        """``(x, y, yaw)`` as a float array."""
        return np.array([self.x, self.y, self.yaw])


def arc_displacement(delta_body: ArrayLike, yaw_rad: float) -> FloatArray:
    """World-frame displacement of a constant body twist integrated over one step.

    Args:
        delta_body: Body-frame increment ``(dx, dy, dyaw)`` over the step (twist * dt), m, m, rad.
        yaw_rad: Heading at the start of the step, rad.

    Returns:
        ``(dx, dy, dyaw)`` in the world frame.
    """
    dx, dy, dyaw = (float(v) for v in np.asarray(delta_body, dtype=np.float64))
    if abs(dyaw) < 1e-6:
        # Series of sin(a)/a and (1 - cos(a))/a, exact to rounding for |a| < 1e-6.
        s_over = 1.0 - dyaw * dyaw / 6.0
        c_over = dyaw / 2.0
    else:
        s_over = math.sin(dyaw) / dyaw
        c_over = (1.0 - math.cos(dyaw)) / dyaw
    local_x = s_over * dx - c_over * dy
    local_y = c_over * dx + s_over * dy
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([c * local_x - s * local_y, s * local_x + c * local_y, dyaw])


@dataclass
class WheelOdometry:
    """Integrates wheel encoder positions into a planar pose.

    Args:
        geometry: Wheel radius and spacing.
        max_wheel_speed: Speed above which a wheel's increment is treated as an encoder jump, rad/s.
        noise: Uncertainty growth model for the covariance.
    """

    geometry: MecanumGeometry
    max_wheel_speed: float = 20.0
    noise: OdometryNoise = field(default_factory=OdometryNoise)
    _pose: FloatArray = field(init=False, repr=False)
    _cov: FloatArray = field(init=False, repr=False)
    _twist: FloatArray = field(init=False, repr=False)
    _last_positions: FloatArray | None = field(init=False, default=None, repr=False)
    _last_stamp_s: float | None = field(init=False, default=None, repr=False)
    distance_m: float = field(init=False, default=0.0)

    def __post_init__(self) -> None:
        if not self.max_wheel_speed > 0.0:
            msg = f"max_wheel_speed must be > 0 rad/s, got {self.max_wheel_speed!r}"
            raise ValueError(msg)
        self.reset()

    def reset(self, pose: Pose2D | None = None) -> None:
        """Set the pose (default: origin), zero the covariance and forget the wheel baseline."""
        start = pose if pose is not None else Pose2D(0.0, 0.0, 0.0)
        self._pose = np.array([start.x, start.y, float(wrap_angle(start.yaw))])
        self._cov = np.zeros((3, 3))
        self._twist = np.zeros(3)
        self._last_positions = None
        self._last_stamp_s = None
        self.distance_m = 0.0

    @property
    def pose(self) -> Pose2D:
        """Current pose in the odometry frame."""
        return Pose2D(float(self._pose[0]), float(self._pose[1]), float(self._pose[2]))

    @property
    def twist(self) -> FloatArray:
        """Body twist ``(vx, vy, wz)`` over the last accepted sample, m/s and rad/s."""
        return self._twist.copy()

    @property
    def pose_covariance(self) -> FloatArray:
        """Covariance of ``(x, y, yaw)``, shape (3, 3)."""
        return self._cov.copy()

    @property
    def twist_covariance(self) -> FloatArray:
        """Covariance of ``(vx, vy, wz)``, shape (3, 3)."""
        return np.eye(3) * self.noise.twist_var

    def update(self, wheel_positions_rad: ArrayLike, stamp_s: float) -> OdometryUpdate:
        """Advance the pose with new wheel positions.

        Args:
            wheel_positions_rad: Continuous (unwrapped) wheel angles, rad, FL FR RL RR.
            stamp_s: Time of the measurement, s.

        Returns:
            What was done with the sample; anything but ``UPDATED``/``INITIALIZED`` deserves a
            warning from the caller.
        """
        q = np.asarray(wheel_positions_rad, dtype=np.float64).reshape(4)
        if not (np.all(np.isfinite(q)) and math.isfinite(stamp_s)):
            return OdometryUpdate.SKIPPED_NON_FINITE
        if self._last_positions is None or self._last_stamp_s is None:
            self._rebase(q, stamp_s)
            return OdometryUpdate.INITIALIZED
        dt = stamp_s - self._last_stamp_s
        if dt <= 0.0:
            self._rebase(q, stamp_s)
            return OdometryUpdate.SKIPPED_TIME_NOT_INCREASING
        dq = q - self._last_positions
        # Allow 50 % over the speed limit plus a small absolute slack for timestamp jitter.
        if np.max(np.abs(dq)) > 1.5 * self.max_wheel_speed * dt + 0.05:
            self._rebase(q, stamp_s)
            self._twist = np.zeros(3)
            return OdometryUpdate.SKIPPED_POSITION_JUMP
        delta_body = self.geometry.twist_from_wheel_speeds(dq)
        self._propagate_covariance(delta_body)
        step = arc_displacement(delta_body, float(self._pose[2]))
        self._pose = self._pose + step
        self._pose[2] = float(wrap_angle(self._pose[2]))
        self._twist = delta_body / dt
        self.distance_m += float(math.hypot(delta_body[0], delta_body[1]))
        self._rebase(q, stamp_s)
        return OdometryUpdate.UPDATED

    def _rebase(self, q: FloatArray, stamp_s: float) -> None:
        self._last_positions = q
        self._last_stamp_s = stamp_s

    def _propagate_covariance(self, delta_body: FloatArray) -> None:
        dx, dy, dyaw = delta_body
        yaw = self._pose[2]
        c, s = math.cos(yaw), math.sin(yaw)
        # Jacobian of the pose update with respect to the pose (first order in the step).
        f = np.array([[1.0, 0.0, -s * dx - c * dy], [0.0, 1.0, c * dx - s * dy], [0.0, 0.0, 1.0]])
        # Jacobian with respect to the body-frame increment.
        g = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        dist = math.hypot(dx, dy)
        q = np.diag(
            [
                self.noise.translation_var_per_m * dist,
                self.noise.translation_var_per_m * dist,
                self.noise.yaw_var_per_rad * abs(dyaw) + self.noise.yaw_var_per_m * dist,
            ]
        )
        self._cov = f @ self._cov @ f.T + g @ q @ g.T
