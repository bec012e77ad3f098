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
from mecanum_kinematics.frames import wrap_angle_of
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.noise import ImuNoise, OdometryNoise
from mecanum_kinematics.pose import Pose2D, arc_displacement_of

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

    One sample at a time in plain floats, except the 10x10 covariance: numpy's per-call overhead
    on 3- and 4-element vectors would cost more than the arithmetic (it runs at the wheel rate).

    The covariance is that of ``(x, y, yaw)`` and of the errors that stay with a robot: the
    wheels' per-axis scale errors ``(ex, ey, eyaw)``, for a heading from the gyro the gyro's
    bias ``b`` (left by the start-up calibration; it walks) and scale error ``s``, and for the
    wheels' own heading its coupling ``(kx, ky)`` to the travel (the turn unequal wheels count
    per metre, :meth:`OdometryNoise.coupling_covariance`). A gyro heading drifts by
    ``b t + s dyaw``: its variance grows with the square of the time, not the time.

    Args:
        geometry: Wheel radius and spacing.
        max_wheel_speed: Speed above which a wheel's increment is treated as an encoder jump, rad/s.
        noise: Uncertainty growth model for the covariance.
        calibration: Per-axis factors on the body increment (default: none).
        imu_noise: The gyro's noise, bias and scale error (for a gyro heading).
    """

    geometry: MecanumGeometry
    max_wheel_speed: float = 20.0
    noise: OdometryNoise = field(default_factory=OdometryNoise)
    calibration: OdometryCalibration = field(default_factory=OdometryCalibration)
    imu_noise: ImuNoise = field(default_factory=ImuNoise)
    _pose: tuple[float, float, float] = field(init=False, repr=False)
    _cov: FloatArray = field(init=False, repr=False)
    _transition: FloatArray = field(init=False, repr=False)
    _twist_cov: FloatArray = field(init=False, repr=False)
    _twist_seen: bool = field(init=False, default=False, repr=False)
    _twist: tuple[float, float, float] = field(init=False, repr=False)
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
        self._pose = (float(start.x), float(start.y), wrap_angle_of(float(start.yaw)))
        # Covariance of (x, y, yaw) and the robot's per-axis scale errors, which are constant:
        # their share of the position error grows with the distance, as it does on a real robot.
        self._cov = np.zeros((10, 10))
        self._cov[3:6, 3:6] = self.noise.scale_covariance()
        self._cov[6, 6] = self.imu_noise.bias_std_rad_s**2
        self._cov[7, 7] = self.imu_noise.scale_std**2
        self._cov[8:10, 8:10] = self.noise.coupling_covariance()
        self._transition = np.eye(10)  # filled in by each step (_propagate_covariance)
        self._twist = (0.0, 0.0, 0.0)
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
        return Pose2D(*self._pose)

    @property
    def twist(self) -> FloatArray:
        """Body twist ``(vx, vy, wz)`` over the last accepted sample, m/s and rad/s."""
        return np.array(self._twist)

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
        if not (all(map(math.isfinite, q.tolist())) and math.isfinite(stamp_s)):
            return OdometryUpdate.SKIPPED_NON_FINITE
        if self._last_positions is None or self._last_stamp_s is None:
            self._rebase(q, stamp_s)
            return OdometryUpdate.INITIALIZED
        dt = stamp_s - self._last_stamp_s
        if dt <= 0.0:
            self._rebase(q, stamp_s)
            return OdometryUpdate.SKIPPED_TIME_NOT_INCREASING
        fl, fr, rl, rr = (q - self._last_positions).tolist()
        # Allow 50 % over the speed limit plus a small absolute slack for timestamp jitter.
        if max(abs(fl), abs(fr), abs(rl), abs(rr)) > 1.5 * self.max_wheel_speed * dt + 0.05:
            self._rebase(q, stamp_s)
            self._twist = (0.0, 0.0, 0.0)
            self._twist_seen = False
            return OdometryUpdate.SKIPPED_POSITION_JUMP
        bx, by, byaw = self.geometry.twist_of(fl, fr, rl, rr)
        cal = self.calibration
        dx, dy, dyaw = bx * cal.scale_x, by * cal.scale_y, byaw * cal.scale_yaw
        gyro = yaw_increment_rad is not None and math.isfinite(yaw_increment_rad)
        if yaw_increment_rad is not None and gyro:
            dyaw = float(yaw_increment_rad)
        twist = (dx / dt, dy / dt, dyaw / dt)
        self._propagate_covariance((dx, dy, dyaw), twist, dt_s=dt, gyro_heading=gyro)
        x, y, yaw = self._pose
        step_x, step_y, step_yaw = arc_displacement_of(dx, dy, dyaw, yaw)
        self._pose = (x + step_x, y + step_y, wrap_angle_of(yaw + step_yaw))
        self._twist = twist
        self.distance_m += math.hypot(dx, dy)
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
        self,
        delta_body: tuple[float, float, float],
        twist: tuple[float, float, float],
        *,
        dt_s: float,
        gyro_heading: bool,
    ) -> None:
        dx, dy, dyaw = delta_body
        yaw = self._pose[2]
        c, s = math.cos(yaw), math.sin(yaw)
        n = self.noise
        accel = 0.0  # the first interval: no previous velocity to compare with
        if self._twist_seen:
            accel = math.hypot(twist[0] - self._twist[0], twist[1] - self._twist[1]) / dt_s
        cal = self.calibration
        # The rate noise is diagonal (OdometryNoise.velocity_variances), and so is its share
        # of this step, ``q``.
        rate_x, rate_y, rate_yaw = n.velocity_variances(
            self.geometry,
            (cal.scale_x, cal.scale_y, cal.scale_yaw),
            twist,
            accel_m_s2=accel,
            dt_s=dt_s,
        )
        dt2 = dt_s**2
        qx, qy, qyaw = rate_x * dt2, rate_y * dt2, rate_yaw * dt2
        scaled_yaw = dyaw
        gyro_dt = gyro_dyaw = 0.0
        coupled_dx, coupled_dy = dx, dy  # the wheels' heading turns by kx dx + ky dy too
        if gyro_heading:
            # The gyro does not see wheel slip: its white noise integrates into a random walk,
            # and its bias and scale error (states 6, 7) drift the heading by b dt + s dyaw.
            imu = self.imu_noise
            scaled_yaw = 0.0  # nor the wheels' yaw scale error
            # White noise, and the rate wobble the sample aliases (one sample per interval).
            # The bias drifts the heading in every step, also while the firmware reports 0 (its
            # deadband): the chassis' rate wobble (rate_alias_std_rad_s) dithers the deadband,
            # so while the heading is held the bias passes with the gain that dither gives
            # (ImuNoise.deadband_bias_gain: 0.85 for the packaged figures), in full when turning.
            qyaw = (
                imu.noise_density_rad_s_sqrt_hz**2 * dt_s + (imu.rate_alias_std_rad_s * dt_s) ** 2
            )
            held = abs(dyaw) <= imu.dither_rate_rad_s * dt_s
            gyro_dt = dt_s * imu.deadband_bias_gain if held else dt_s
            gyro_dyaw = dyaw
            coupled_dx = coupled_dy = 0.0
        # State (x, y, yaw, ex, ey, eyaw, b, s, kx, ky): pose, the constant per-axis scale
        # errors e, which enter the body increment as diag(increment) @ e (g is the rotation by
        # the heading), the gyro's bias and scale error, and the wheels' heading coupling.
        a = self._transition  # identity but for the entries set here
        a[0, 2] = -s * dx - c * dy
        a[1, 2] = c * dx - s * dy
        a[0, 3], a[0, 4] = c * dx, -s * dy  # a[:3, 3:6] = g @ diag(increment)
        a[1, 3], a[1, 4] = s * dx, c * dy
        a[2, 5] = scaled_yaw
        a[2, 6], a[2, 7] = gyro_dt, gyro_dyaw
        a[2, 8], a[2, 9] = coupled_dx, coupled_dy
        cov = a @ self._cov @ a.T
        if gyro_heading:
            cov[6, 6] += self.imu_noise.bias_walk_rad_s_sqrt_s**2 * dt_s
        # + g @ diag(q) @ g.T on the pose block (its x-y part; yaw is not rotated).
        cqx, sqy, sqx, cqy = c * qx, s * qy, s * qx, c * qy
        cov[0, 0] += cqx * c + sqy * s
        cov[0, 1] += cqx * s - sqy * c
        cov[1, 0] += sqx * c - cqy * s
        cov[1, 1] += sqx * s + cqy * c
        cov[2, 2] += qyaw
        self._cov = cov
        # Twist: the rate noise plus diag(u) @ cov_e @ diag(u), u the scaled increment per second
        # (with a gyro heading, wz is the gyro's: its noise, bias and scale error).
        ux, uy, uyaw = dx / dt_s, dy / dt_s, scaled_yaw / dt_s
        if gyro_heading:
            wz = dyaw / dt_s
            rate_yaw = self.imu_noise.mean_rate_var(dt_s) + cov[6, 6] + wz * wz * cov[7, 7]
        else:  # the coupling's share of wz: (ux, uy) @ cov_k @ (ux, uy)
            (k00, k01), (_, k11) = cov[8:10, 8:10].tolist()
            rate_yaw += ux * ux * k00 + 2.0 * ux * uy * k01 + uy * uy * k11
        (e00, e01, e02), (e10, e11, e12), (e20, e21, e22) = cov[3:6, 3:6].tolist()
        self._twist_cov = np.array(
            [
                [ux * e00 * ux + rate_x, ux * e01 * uy, ux * e02 * uyaw],
                [uy * e10 * ux, uy * e11 * uy + rate_y, uy * e12 * uyaw],
                [uyaw * e20 * ux, uyaw * e21 * uy, uyaw * e22 * uyaw + rate_yaw],
            ]
        )
        self._twist_seen = True
