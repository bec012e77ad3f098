"""Wheel odometry: wheel encoder positions -> planar pose, twist and covariance.

The odometry integrates wheel *position* increments, not velocities, so no encoder count is lost
between samples whatever the sample rate. Over one sample the body twist is taken as constant
and the pose is advanced along the exact arc (:func:`~mecanum_kinematics.pose.arc_displacement`).

:class:`OdometryCalibration` holds per-axis factors on the body-frame increment, measured against
the true motion (``mecanum-bringup calibrate`` in simulation; measured runs on a robot): rollers
that slip or roll on a smaller radius make the plain kinematics over- or under-count. A heading
from elsewhere (the IMU) comes in through ``update(..., yaw_increment_rad=...)``; see
:mod:`mecanum_kinematics.heading`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_kinematics.estimator import (
    HeadingSource,
    ImuSample,
    OdometrySample,
    OdometryUpdate,
)
from mecanum_kinematics.frames import wrap_angle
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.noise import OdometryNoise
from mecanum_kinematics.pose import Pose2D, arc_displacement

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class OdometryCalibration:
    """Per-axis factors on the wheel odometry's body-frame increment (1.0: the plain kinematics).

    A factor is true motion over odometry motion along that axis, so ``scale_y = 0.984`` corrects
    an odometry that counts 1.6 % too much sideways motion. ``scale_yaw`` applies only to the
    heading from the wheels, not to a gyro heading.

    Attributes:
        scale_x: Factor on the forward increment.
        scale_y: Factor on the sideways increment.
        scale_yaw: Factor on the wheel-derived heading increment.
    """

    scale_x: float = 1.0
    scale_y: float = 1.0
    scale_yaw: float = 1.0

    def __post_init__(self) -> None:
        for name in ("scale_x", "scale_y", "scale_yaw"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (math.isfinite(value) and value > 0.0):
                msg = f"{name} must be a finite number > 0, got {value!r}"
                raise ValueError(msg)

    def as_array(self) -> FloatArray:
        """``(scale_x, scale_y, scale_yaw)`` as a float array."""
        return np.array([self.scale_x, self.scale_y, self.scale_yaw])


@dataclass
class WheelOdometry:
    """Integrates wheel encoder positions into a planar pose.

    Args:
        geometry: Wheel radius and spacing.
        max_wheel_speed: Speed above which a wheel's increment is treated as an encoder jump, rad/s.
        noise: Uncertainty growth model for the covariance.
        calibration: Per-axis factors on the body increment (default: none).
    """

    geometry: MecanumGeometry
    max_wheel_speed: float = 20.0
    noise: OdometryNoise = field(default_factory=OdometryNoise)
    calibration: OdometryCalibration = field(default_factory=OdometryCalibration)
    _pose: FloatArray = field(init=False, repr=False)
    _cov: FloatArray = field(init=False, repr=False)
    _twist_cov: FloatArray = field(init=False, repr=False)
    _twist_seen: bool = field(init=False, default=False, repr=False)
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
        # Covariance of (x, y, yaw) and the robot's per-axis scale errors, which are constant:
        # their share of the position error grows with the distance, as it does on a real robot.
        self._cov = np.zeros((6, 6))
        self._cov[3:, 3:] = self.noise.scale_covariance()
        self._twist = np.zeros(3)
        self._twist_seen = False
        self._twist_cov = np.diag(np.full(3, 1e-6))  # at rest, before any interval
        self._last_positions = None
        self._last_stamp_s = None
        self.distance_m = 0.0

    @property
    def last_stamp_s(self) -> float | None:
        """Stamp of the baseline sample (the last one accepted), s; None before the first."""
        return self._last_stamp_s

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
        return self._cov[:3, :3].copy()

    @property
    def twist_covariance(self) -> FloatArray:
        """Covariance of ``(vx, vy, wz)``, shape (3, 3) (wz tighter after a gyro heading)."""
        return self._twist_cov.copy()

    def sample(
        self, stamp_s: float, result: OdometryUpdate, heading: HeadingSource | None = None
    ) -> OdometrySample:
        """The current state as an :class:`OdometrySample` (to publish after an update)."""
        return OdometrySample.of(self, stamp_s, result, heading)

    def update(
        self,
        wheel_positions_rad: ArrayLike,
        stamp_s: float,
        *,
        yaw_increment_rad: float | None = None,
    ) -> OdometryUpdate:
        """Advance the pose with new wheel positions.

        Args:
            wheel_positions_rad: Continuous (unwrapped) wheel angles, rad, FL FR RL RR.
            stamp_s: Time of the measurement, s.
            yaw_increment_rad: Heading change since the previous sample from another sensor
                (a gyro), rad; replaces the wheels' heading change. None (or not finite): the
                wheels' heading, scaled by ``calibration.scale_yaw``.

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
            self._twist_seen = False
            return OdometryUpdate.SKIPPED_POSITION_JUMP
        delta_body = self.geometry.twist_from_wheel_speeds(dq) * self.calibration.as_array()
        gyro = yaw_increment_rad is not None and math.isfinite(yaw_increment_rad)
        if yaw_increment_rad is not None and gyro:
            delta_body[2] = yaw_increment_rad
        self._propagate_covariance(delta_body, dt_s=dt, gyro_heading=gyro)
        step = arc_displacement(delta_body, float(self._pose[2]))
        self._pose = self._pose + step
        self._pose[2] = float(wrap_angle(self._pose[2]))
        self._twist = delta_body / dt
        self.distance_m += float(math.hypot(delta_body[0], delta_body[1]))
        self._rebase(q, stamp_s)
        return OdometryUpdate.UPDATED

    # -- OdometryEstimator: the wheels alone ------------------------------------------------

    @property
    def imu_timeout_s(self) -> float | None:
        """None: this odometry does not use the IMU."""
        return None

    def on_wheels(
        self, wheel_positions_rad: ArrayLike, stamp_s: float, *, now_s: float
    ) -> list[OdometrySample]:
        """Update with a wheel sample and return it (``now_s`` is not needed)."""
        del now_s
        return [self.sample(stamp_s, self.update(wheel_positions_rad, stamp_s))]

    def on_imu(self, sample: ImuSample, *, now_s: float) -> list[OdometrySample]:
        """Ignored: the wheels alone."""
        del sample, now_s
        return []

    def poll(self, now_s: float) -> list[OdometrySample]:
        """Nothing is ever held back."""
        del now_s
        return []

    def take_warnings(self) -> list[str]:
        """No warnings of its own (skipped samples say so in their ``result``)."""
        return []

    def _rebase(self, q: FloatArray, stamp_s: float) -> None:
        self._last_positions = q
        self._last_stamp_s = stamp_s

    def _propagate_covariance(
        self, delta_body: FloatArray, *, dt_s: float, gyro_heading: bool
    ) -> None:
        dx, dy, _ = delta_body
        yaw = self._pose[2]
        c, s = math.cos(yaw), math.sin(yaw)
        n = self.noise
        twist = delta_body / dt_s
        accel = math.hypot(twist[0] - self._twist[0], twist[1] - self._twist[1]) / dt_s
        if not self._twist_seen:
            accel = 0.0  # the first interval: no previous velocity to compare with
        rate_cov = n.velocity_covariance(
            self.geometry, self.calibration.as_array(), twist, accel_m_s2=accel, dt_s=dt_s
        )
        step_cov = rate_cov * dt_s**2
        scaled = np.array(delta_body)
        if gyro_heading:
            # The gyro does not see wheel slip: its heading error grows with time only.
            step_cov[2, :] = step_cov[:, 2] = 0.0
            step_cov[2, 2] = n.gyro_yaw_var_per_s * dt_s
            scaled[2] = 0.0  # nor the wheels' yaw scale error
            rate_cov[2, :] = rate_cov[:, 2] = 0.0
            rate_cov[2, 2] = n.gyro_wz_var
        # State (x, y, yaw, ex, ey, eyaw): pose and the constant per-axis scale errors e, which
        # enter the body increment as diag(increment) @ e.
        g = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        a = np.eye(6)
        a[0, 2] = -s * dx - c * dy
        a[1, 2] = c * dx - s * dy
        a[:3, 3:] = g @ np.diag(scaled)
        self._cov = a @ self._cov @ a.T
        self._cov[:3, :3] += g @ step_cov @ g.T
        scale_part = np.diag(scaled / dt_s) @ self._cov[3:, 3:] @ np.diag(scaled / dt_s)
        self._twist_cov = rate_cov + scale_part
        self._twist_seen = True
