"""Wheel + IMU fusion: an extended Kalman filter with an honest covariance. Pure numpy.

State (13): planar pose ``(x, y, yaw)``, the body velocity in the wheels' scale
``u = (1 + e) v`` (what the calibrated kinematics read from the encoders, ``v`` the true
``(vx, vy, wz)``), the z gyro's bias ``b``, the robot's per-axis odometry scale errors
``e = (ex, ey, eyaw)``, the gyro's scale relative to the wheels' heading,
``r = (1 + s) / (1 + eyaw) - 1`` (``s`` the gyro's own scale error), and the wheels' heading
coupling ``k = (kx, ky)``: wheels of unequal radius count a turn while the robot translates,
so the true rate is ``wz = u_z (1 - eyaw) + kx u_x + ky u_y`` (first order).

Per wheel sample over ``dt`` (the encoders' increments ``dq``):

- **Predict**: ``u`` is a random walk driven by the acceleration the drive allows
  (``accel_std``); the pose moves along the exact arc of the true velocity ``u (1 - e)``
  (:func:`~mecanum_kinematics.pose.arc_displacement`); the bias walks; ``e``, ``k`` are
  constant.
- **Update, wheels**: the body velocity of the increments through the kinematics,
  ``C J+ dq / dt = u + n``, with ``n`` the encoders' quantisation mapped through the
  kinematic pseudo-inverse ``J+`` plus a slip term growing with the surface speed and the
  acceleration (:meth:`~mecanum_kinematics.noise.OdometryNoise.velocity_covariance`).
- **Update, gyro**: the heading change the IMU measured over the same interval (the integral of
  its rate, or the change of its own orientation), ``dyaw / dt = (1 + r) u_z + k . u_xy + b
  + n_g``. The firmware reports |rate| <= 3 LSB as 0: such a reading is censored (the rate plus
  noise lies somewhere in the deadband), taken as its exact likelihood on a grid and
  moment-matched, while the robot stands (see :meth:`FusionFilter._correct`).

Why ``u`` and ``r`` rather than ``v``, ``s``: the common scale of the wheels and the gyro is
not observable (both may read 1 % high), only the ratio of the two is. Measured as
``(1 + e) v`` and ``(1 + s) v_z``, that ratio is a product of estimates whose linearisation
point moves with every sample, and the filter gained information on the common scale that no
measurement holds (the classic EKF inconsistency in an unobservable direction): on the
synthetic robot its heading's share of the NEES was 2.03 over seeds 0-59, against 1.44 for the
wheel-only odometry on the same runs (1.48 now), and 1.19 over seeds 1000-1079 (0.96 now);
``bench/estimation.py --synthetic`` averaged NEES 4.56, outside the band (3.73 after the change
with the same noise figures, inside).
Here the measurements are linear in ``u`` and ``e`` enters only the prediction, so nothing
observes it; ``r`` starts correlated with ``eyaw`` (``r ~ s - eyaw``), so learning ``r`` tells
what it should of ``eyaw``.

At rest no encoder moves: the wheels say ``v = 0`` tightly (a standstill measurement), so the
heading does not drift whatever the gyro does, and the gyro's readings show its bias (through
the deadband, as the share of zeros and the tails of the noise), which is learnt. Turning, only
the ratio of the gyro's and the wheels' scales (``r``) is observable, so the heading's scale
uncertainty is their weighted combination; translating, the coupling ``k`` is (the gyro sees the
turn the wheels miscount; on the realistic robots it is most of the wheels' heading error at a
fixed heading, docs/odometry.md). The unobservable ``ex``, ``ey`` stay at their prior
(the robot-as-built tolerance), so the position covariance grows with the distance as the real
error does. Without the IMU the filter runs on the wheels alone and its heading covariance grows
accordingly.

:class:`FusedOdometry` pairs the wheel samples with the IMU samples covering them
(:class:`~mecanum_kinematics.heading.GyroWheelOdometry`) and drives :class:`FusionFilter`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_kinematics.estimator import HeadingSource, OdometrySample, OdometryUpdate
from mecanum_kinematics.frames import wrap_angle
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.heading import GyroIntegrator, GyroWheelOdometry, ImuYawTrack
from mecanum_kinematics.noise import EstimationNoise, normal_cdf
from mecanum_kinematics.pose import Pose2D, arc_displacement
from mecanum_kinematics.wheel_odometry import OdometryCalibration

FloatArray = NDArray[np.float64]

STATE_SIZE = 13
_POSE = slice(0, 3)
_VEL = slice(3, 6)
_BIAS = 6
_SCALE = slice(7, 10)
_GYRO_SCALE = 10
_COUPLING = slice(11, 13)
_EYAW = 9  # the wheels' heading scale error, within _SCALE
_TRUE_VELOCITY_STATES = np.r_[3:10, 11:13]  # u, b, e, k: what the true velocity depends on
STANDSTILL_S = 0.25
"""No encoder tick for this long means the robot stands, s."""


class FusionFilter:
    """The wheel + gyro EKF (see the module docstring); one call of :meth:`update` per sample.

    Args:
        geometry: The kinematics the controller believes.
        noise: Noise of the wheels and the gyro (default: the packaged robot's).
        calibration: Per-axis factors applied to the wheels' body increment.
        max_wheel_speed: Speed above which a wheel's increment is an encoder jump, rad/s.
    """

    def __init__(
        self,
        geometry: MecanumGeometry,
        *,
        noise: EstimationNoise | None = None,
        calibration: OdometryCalibration | None = None,
        max_wheel_speed: float = 20.0,
    ) -> None:
        if not (math.isfinite(max_wheel_speed) and max_wheel_speed > 0.0):
            msg = f"max_wheel_speed must be > 0 rad/s, got {max_wheel_speed!r}"
            raise ValueError(msg)
        self.geometry = geometry
        self.noise = noise if noise is not None else EstimationNoise()
        self.calibration = calibration if calibration is not None else OdometryCalibration()
        self.max_wheel_speed = max_wheel_speed
        self._scale = self.calibration.as_array()
        self._jp = self._scale[:, None] * geometry.inverse_jacobian
        self.x = np.zeros(STATE_SIZE)
        self.P = np.zeros((STATE_SIZE, STATE_SIZE))
        self._last_positions: FloatArray | None = None
        self._last_stamp_s: float | None = None
        self._wheel_velocity = np.zeros(3)
        self._still_s = 0.0
        self.gyro_updates = 0
        """Samples updated with a gyro heading change."""
        # The robot's own unknowns start at their prior; a reset keeps what was learnt of them.
        self.P[_BIAS, _BIAS] = self.noise.imu.bias_std_rad_s**2
        scale_cov = self.noise.wheels.scale_covariance()
        self.P[_SCALE, _SCALE] = scale_cov
        # The gyro's scale relative to the wheels' heading, r = (1 + s) / (1 + e_yaw) - 1, about
        # s - e_yaw: its prior is the sum of the two and it is correlated with e_yaw.
        self.P[_GYRO_SCALE, _GYRO_SCALE] = self.noise.imu.scale_std**2 + scale_cov[2, 2]
        self.P[_GYRO_SCALE, _EYAW] = self.P[_EYAW, _GYRO_SCALE] = -scale_cov[2, 2]
        self.P[_COUPLING, _COUPLING] = self.noise.wheels.coupling_covariance()
        self.reset()

    # -- the interface GyroWheelOdometry drives -------------------------------------------

    def reset(self, pose: Pose2D | None = None) -> None:
        """Start at ``pose`` (default: origin), at rest, with no uncertainty of the pose.

        The learnt gyro bias and scale errors (and their covariance) are kept: they belong to
        the robot, not to where it was put down.
        """
        start = pose if pose is not None else Pose2D(0.0, 0.0, 0.0)
        robot_x = self.x[_BIAS:].copy()
        robot_p = self.P[_BIAS:, _BIAS:].copy()
        self.x = np.zeros(STATE_SIZE)
        self.x[_POSE] = (start.x, start.y, float(wrap_angle(start.yaw)))
        self.x[_BIAS:] = robot_x
        self.P = np.zeros((STATE_SIZE, STATE_SIZE))
        self.P[_VEL, _VEL] = np.diag([1e-6, 1e-6, 1e-6])  # put down at rest
        self.P[_BIAS:, _BIAS:] = robot_p
        self._last_positions = None
        self._last_stamp_s = None
        self._wheel_velocity = np.zeros(3)

    @property
    def last_stamp_s(self) -> float | None:
        """Stamp of the last wheel sample taken, s; None before the first."""
        return self._last_stamp_s

    @property
    def pose(self) -> Pose2D:
        """Estimated pose."""
        return Pose2D(float(self.x[0]), float(self.x[1]), float(self.x[2]))

    @property
    def twist(self) -> FloatArray:
        """Estimated body velocity ``(vx, vy, wz)``, m/s and rad/s."""
        return self._true_velocity()

    @property
    def gyro_bias_rad_s(self) -> float:
        """Estimated gyro bias, rad/s."""
        return float(self.x[_BIAS])

    @property
    def heading_coupling_rad_m(self) -> FloatArray:
        """Estimated heading coupling ``(kx, ky)`` of the wheels, rad/m."""
        return np.asarray(self.x[_COUPLING], dtype=np.float64)

    @property
    def heading_coupling_covariance(self) -> FloatArray:
        """Covariance of :attr:`heading_coupling_rad_m`, shape (2, 2), (rad/m)^2."""
        return np.asarray(self.P[_COUPLING, _COUPLING], dtype=np.float64)

    @property
    def pose_covariance(self) -> FloatArray:
        """Covariance of ``(x, y, yaw)``, shape (3, 3)."""
        return np.array(self.P[_POSE, _POSE])

    @property
    def twist_covariance(self) -> FloatArray:
        """Covariance of ``(vx, vy, wz)``, shape (3, 3)."""
        j = self._true_velocity_jacobian()
        p = self.P[np.ix_(_TRUE_VELOCITY_STATES, _TRUE_VELOCITY_STATES)]
        return np.asarray(j @ p @ j.T, dtype=np.float64)

    def _true_velocity(self) -> FloatArray:
        """``u (1 - e)``, and the heading's coupling ``kx ux + ky uy`` (first order)."""
        u = self.x[_VEL]
        v = u * (1.0 - self.x[_SCALE])
        v[2] += float(self.x[_COUPLING] @ u[:2])
        return np.asarray(v, dtype=np.float64)

    def _velocity_gain(self) -> FloatArray:
        """d(true velocity) / du, shape (3, 3)."""
        d = np.diag(1.0 - self.x[_SCALE])
        d[2, :2] = self.x[_COUPLING]
        return d

    def _true_velocity_jacobian(self) -> FloatArray:
        """d(true velocity) / d(u, b, e, k), shape (3, 9)."""
        u = self.x[_VEL]
        j = np.zeros((3, 9))
        j[:, 0:3] = self._velocity_gain()
        j[:, 4:7] = -np.diag(u)
        j[2, 7:9] = u[:2]
        return j

    def sample(
        self, stamp_s: float, result: OdometryUpdate, heading: HeadingSource | None = None
    ) -> OdometrySample:
        """The current estimate as an :class:`OdometrySample`."""
        return OdometrySample.of(self, stamp_s, result, heading)

    def update(
        self,
        wheel_positions_rad: ArrayLike,
        stamp_s: float,
        *,
        yaw_increment_rad: float | None = None,
    ) -> OdometryUpdate:
        """Predict to ``stamp_s`` and update with the wheels and (if given) the gyro.

        Args:
            wheel_positions_rad: Continuous wheel angles, rad, FL FR RL RR.
            stamp_s: Time of the measurement, s.
            yaw_increment_rad: Heading change the IMU measured since the previous sample, rad;
                None (or not finite): the wheels alone.

        Returns:
            What was done. After an encoder jump (a servo reboot) the interval is predicted at
            the last velocity, corrected by the gyro, and the sample becomes the new baseline:
            the pose keeps going, its covariance grows, and no jump enters the pose.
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
        gyro = yaw_increment_rad is not None and math.isfinite(yaw_increment_rad)
        gyro_rate = yaw_increment_rad / dt if yaw_increment_rad is not None and gyro else None
        self._predict(dt)
        jump = bool(np.max(np.abs(dq)) > 1.5 * self.max_wheel_speed * dt + 0.05)
        wheels = None if jump else (self._jp @ dq) / dt
        self._correct(wheels, gyro_rate, dt)
        if gyro_rate is not None:
            self.gyro_updates += 1
        self._rebase(q, stamp_s)
        return OdometryUpdate.SKIPPED_POSITION_JUMP if jump else OdometryUpdate.UPDATED

    # -- the filter ---------------------------------------------------------------------------

    def _rebase(self, q: FloatArray, stamp_s: float) -> None:
        self._last_positions = q
        self._last_stamp_s = stamp_s

    def _predict(self, dt: float) -> None:
        x = self.x
        yaw = float(x[2])
        u = x[_VEL]
        v = self._true_velocity()
        gain = self._velocity_gain()
        delta = v * dt
        c, s = math.cos(yaw), math.sin(yaw)
        step = arc_displacement(delta, yaw)
        # d(world step)/d(body increment), first order in the turn of the step.
        dx, dy, dth = delta
        local = np.array([[1.0, -dth / 2.0, -dy / 2.0], [dth / 2.0, 1.0, dx / 2.0]])
        rot = np.array([[c, -s], [s, c]])
        g = np.zeros((3, 3))
        g[:2, :] = rot @ local
        g[2, 2] = 1.0
        f = np.eye(STATE_SIZE)
        f[0, 2] = -step[1]
        f[1, 2] = step[0]
        f[_POSE, _VEL] = g @ gain * dt
        f[_POSE, _SCALE] = -g @ np.diag(u) * dt
        f[_POSE, _COUPLING] = np.outer(g[:, 2], u[:2]) * dt
        n = self.noise
        accel_var = np.array(
            [n.wheels.accel_std_m_s2, n.wheels.accel_std_m_s2, n.wheels.angular_accel_std_rad_s2]
        )
        qv = np.diag(np.square(accel_var * dt))
        # The velocity noise w enters the velocity and, through this step, the pose.
        lw = np.zeros((STATE_SIZE, 3))
        lw[_POSE, :] = g @ gain * dt
        lw[_VEL, :] = np.eye(3)
        self.P = f @ self.P @ f.T + lw @ qv @ lw.T
        self.P[_BIAS, _BIAS] += n.imu.bias_walk_rad_s_sqrt_s**2 * dt
        x[_POSE] = x[_POSE] + step
        x[2] = float(wrap_angle(x[2]))

    def _correct(self, wheels: FloatArray | None, gyro_rate: float | None, dt: float) -> None:
        """The wheel update, then the gyro update (sequential: their noises are independent)."""
        x = self.x
        if wheels is not None:
            accel = float(np.hypot(*(wheels[:2] - self._wheel_velocity[:2]))) / dt
            self._wheel_velocity = wheels
            r_w = self.noise.wheels.velocity_covariance(
                self.geometry, self._scale, wheels, accel_m_s2=accel, dt_s=dt
            )
            self._still_s = self._still_s + dt if not np.any(wheels) else 0.0
            if self._still_s >= STANDSTILL_S:
                # No encoder has moved by a tick for a while: the servos hold the robot still.
                # Quantisation then does not average out over samples (the wheels stay within
                # one tick), so the standstill is a measurement of its own: the rate of a held
                # robot. (One sample without a tick is not enough: a slow wheel has those too.)
                r_w = np.diag(np.square(self.noise.wheels.standstill_std))
            h = np.zeros((3, STATE_SIZE))
            h[:, _VEL] = np.eye(3)
            self._update(h, wheels - x[_VEL], r_w)
        if gyro_rate is None:
            return
        x = self.x
        h_g = np.zeros((1, STATE_SIZE))
        # The gyro sees the true rate, (1 + s) v_z = (1 + r) u_z + k . u_xy (first order).
        coupling = x[_COUPLING]
        h_g[0, 3:5] = coupling
        h_g[0, 5] = 1.0 + x[_GYRO_SCALE]
        h_g[0, _BIAS] = 1.0
        h_g[0, _GYRO_SCALE] = x[5]
        h_g[0, _COUPLING] = x[3:5]
        predicted = float((1.0 + x[_GYRO_SCALE]) * x[5] + x[_BIAS] + coupling @ x[3:5])
        r_g = self.noise.imu.mean_rate_var(dt)
        imu = self.noise.imu
        if imu.deadband_rad_s > 0.0 and abs(gyro_rate) <= imu.deadband_rad_s:
            # Inside the firmware's deadband the reading is 0 whatever the rate: a censored
            # measurement. Its likelihood (the chance that rate + noise rounds into the
            # deadband) is taken on a grid and matched to an equivalent Gaussian measurement.
            # Only at standstill: moving, the chassis' rate wobbles (rollers, 2-8 Hz, std
            # rate_alias_std_rad_s, more than the deadband), so successive zeros are not
            # independent looks at the bias, and taking each as one made the heading
            # overconfident (end-of-run NEES of the heading 2.8x its honest share on realistic
            # robots, docs/odometry.md). A standing robot does not wobble. (Taken as censored
            # with the wobble in its noise instead, they cost accuracy: replayed on seeds 0-4,
            # mean end heading error 0.525 deg against 0.242 skipped.)
            if self._still_s < STANDSTILL_S:
                return
            prior_var = float((h_g @ self.P @ h_g.T)[0, 0])
            equivalent = _censored_measurement(
                predicted,
                prior_var,
                noise_var=imu.still_rate_var(dt),
                edge=imu.deadband_rad_s + imu.quantization_rad_s / 2,
            )
            if equivalent is None:
                return
            z, r_g = equivalent
            self._update(h_g, np.array([z - predicted]), np.array([[r_g]]))
            return
        self._update(h_g, np.array([gyro_rate - predicted]), np.array([[r_g]]))

    def _update(self, h: FloatArray, residual: FloatArray, r: FloatArray) -> None:
        s = h @ self.P @ h.T + r
        k = np.linalg.solve(s, h @ self.P).T
        self.x = self.x + k @ residual
        self.x[2] = float(wrap_angle(self.x[2]))
        i_kh = np.eye(STATE_SIZE) - k @ h
        p = i_kh @ self.P @ i_kh.T + k @ r @ k.T  # Joseph form: stays symmetric, >= 0
        self.P = 0.5 * (p + p.T)


def _censored_measurement(
    mean: float, var: float, *, noise_var: float, edge: float
) -> tuple[float, float] | None:
    """A reading known only to lie within ``+-edge``, as an equivalent Gaussian measurement.

    The prior of the true reading is ``N(mean, var)``; the reading is ``y + n`` with
    ``n ~ N(0, noise_var)``, reported as 0 when ``|y + n| <= edge``. The posterior of ``y`` is
    moment-matched on a grid; the Gaussian measurement ``(z, r)`` that gives the same posterior is
    returned (None when the reading tells nothing, e.g. the prior is far narrower than the band).
    """
    std = math.sqrt(max(var, 1e-18))
    y = mean + std * np.linspace(-6.0, 6.0, 121)
    prior = np.exp(-0.5 * ((y - mean) / std) ** 2)
    noise_std = math.sqrt(noise_var)
    like = normal_cdf((edge - y) / noise_std) - normal_cdf((-edge - y) / noise_std)
    post = prior * like
    total = float(np.sum(post))
    if not total > 0.0:
        return None
    post_mean = float(np.sum(post * y) / total)
    post_var = float(np.sum(post * (y - post_mean) ** 2) / total)
    if not 0.0 < post_var < 0.999 * var:
        return None
    r = 1.0 / (1.0 / post_var - 1.0 / var)
    z = mean + (post_mean - mean) * (var + r) / var
    return z, r


class FusedOdometry(GyroWheelOdometry):
    """The wheel + IMU filter as an :class:`~mecanum_kinematics.estimator.OdometryEstimator`.

    Each wheel sample waits for the IMU data covering it (at most ``imu_timeout_s`` on the
    wall clock), exactly as the gyro heading does; then :class:`FusionFilter` takes both. An IMU
    that stops or sends NaN: after the time-out the filter runs on the wheels alone (the node
    warns once) and its heading covariance grows until the IMU is back.

    Args:
        geometry: The kinematics.
        imu_timeout_s: Longest wall-clock wait for the IMU, s.
        noise: Sensor noise (default: the packaged robot's ``estimation:`` section).
        calibration: Per-axis factors of the wheel increments.
        max_wheel_speed: Encoder-jump threshold speed, rad/s.
        use_orientation: Take the IMU's heading changes from its orientation, not its rate.
    """

    def __init__(
        self,
        geometry: MecanumGeometry,
        *,
        imu_timeout_s: float,
        noise: EstimationNoise | None = None,
        calibration: OdometryCalibration | None = None,
        max_wheel_speed: float = 20.0,
        use_orientation: bool = False,
    ) -> None:
        self.filter = FusionFilter(
            geometry, noise=noise, calibration=calibration, max_wheel_speed=max_wheel_speed
        )
        track = ImuYawTrack() if use_orientation else GyroIntegrator()
        super().__init__(self.filter, gyro_timeout_s=imu_timeout_s, track=track)
