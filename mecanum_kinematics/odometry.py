"""Wheel odometry: wheel encoder positions -> planar pose, twist and covariance.

The odometry integrates wheel *position* increments, not velocities, so no encoder count is lost
between samples whatever the sample rate. Over one sample the body twist is taken as constant
and the pose is advanced along the exact arc (a constant twist traces a circular arc), not by an
Euler step, so a robot driving a circle at any rate closes the circle.

Two refinements make it good enough to steer by (see ``docs/odometry.md``):

- :class:`OdometryCalibration`: per-axis factors on the body-frame increment, measured against
  the true motion (``mecanum-bringup calibrate`` in simulation; measured runs on a robot). Rollers
  that slip or roll on a smaller radius make the plain kinematics over- or under-count.
- A gyro heading: ``WheelOdometry.update(..., yaw_increment_rad=...)`` takes the heading change
  over the sample from elsewhere, usually the IMU's z gyro integrated by :class:`GyroIntegrator`;
  :class:`GyroWheelOdometry` pairs each wheel sample with the gyro samples covering it.
"""

from __future__ import annotations

import enum
import math
from collections import deque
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
        gyro_yaw_var_per_s: Variance of the heading error added per second when the heading
            comes from a gyro, rad^2/s (angle random walk plus bias drift: an MEMS gyro of
            ~0.01 deg/s/sqrt(Hz) gives 3e-8; the default leaves room for an uncalibrated bias).
        gyro_wz_var: Variance of wz when it comes from a gyro, (rad/s)^2.
    """

    translation_var_per_m: float = 1e-4
    yaw_var_per_rad: float = 1e-3
    yaw_var_per_m: float = 1e-4
    twist_var: float = 1e-4
    gyro_yaw_var_per_s: float = 1e-6
    gyro_wz_var: float = 1e-6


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
        calibration: Per-axis factors on the body increment (default: none).
    """

    geometry: MecanumGeometry
    max_wheel_speed: float = 20.0
    noise: OdometryNoise = field(default_factory=OdometryNoise)
    calibration: OdometryCalibration = field(default_factory=OdometryCalibration)
    _pose: FloatArray = field(init=False, repr=False)
    _cov: FloatArray = field(init=False, repr=False)
    _twist: FloatArray = field(init=False, repr=False)
    _last_positions: FloatArray | None = field(init=False, default=None, repr=False)
    _last_stamp_s: float | None = field(init=False, default=None, repr=False)
    _gyro_heading: bool = field(init=False, default=False, repr=False)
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
        self._gyro_heading = False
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
        return self._cov.copy()

    @property
    def twist_covariance(self) -> FloatArray:
        """Covariance of ``(vx, vy, wz)``, shape (3, 3) (wz tighter after a gyro heading)."""
        n = self.noise
        wz_var = n.gyro_wz_var if self._gyro_heading else n.twist_var
        return np.diag([n.twist_var, n.twist_var, wz_var])

    def sample(
        self, stamp_s: float, result: OdometryUpdate, heading: HeadingSource | None = None
    ) -> OdometrySample:
        """The current state as an :class:`OdometrySample` (to publish after an update)."""
        return OdometrySample(
            stamp_s=stamp_s,
            result=result,
            heading=heading if heading is not None else HeadingSource.WHEELS,
            pose=self.pose,
            twist=self.twist,
            pose_covariance=self.pose_covariance,
            twist_covariance=self.twist_covariance,
        )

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
            return OdometryUpdate.SKIPPED_POSITION_JUMP
        delta_body = self.geometry.twist_from_wheel_speeds(dq) * self.calibration.as_array()
        gyro = yaw_increment_rad is not None and math.isfinite(yaw_increment_rad)
        if gyro:
            delta_body[2] = float(yaw_increment_rad)  # type: ignore[arg-type]
        self._gyro_heading = gyro
        self._propagate_covariance(delta_body, dt_s=dt, gyro_heading=gyro)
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

    def _propagate_covariance(
        self, delta_body: FloatArray, *, dt_s: float, gyro_heading: bool
    ) -> None:
        dx, dy, dyaw = delta_body
        yaw = self._pose[2]
        c, s = math.cos(yaw), math.sin(yaw)
        # Jacobian of the pose update with respect to the pose (first order in the step).
        f = np.array([[1.0, 0.0, -s * dx - c * dy], [0.0, 1.0, c * dx - s * dy], [0.0, 0.0, 1.0]])
        # Jacobian with respect to the body-frame increment.
        g = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        dist = math.hypot(dx, dy)
        n = self.noise
        if gyro_heading:
            # The gyro does not see wheel slip: its heading error grows with time only.
            yaw_var = n.gyro_yaw_var_per_s * dt_s
        else:
            yaw_var = n.yaw_var_per_rad * abs(dyaw) + n.yaw_var_per_m * dist
        q = np.diag([n.translation_var_per_m * dist, n.translation_var_per_m * dist, yaw_var])
        self._cov = f @ self._cov @ f.T + g @ q @ g.T


class _StampedTrack:
    """Time-stamped samples of one IMU quantity, kept in stamp order (the oldest go first).

    Args:
        max_samples: Samples kept at most.
    """

    def __init__(self, *, max_samples: int = 1000) -> None:
        if max_samples < 2:
            msg = f"max_samples must be >= 2, got {max_samples!r}"
            raise ValueError(msg)
        self._stamps: deque[float] = deque(maxlen=max_samples)
        self._values: deque[float] = deque(maxlen=max_samples)

    def clear(self) -> None:
        """Forget every sample."""
        self._stamps.clear()
        self._values.clear()

    @property
    def latest_stamp_s(self) -> float | None:
        """Stamp of the newest sample, s; None when empty."""
        return self._stamps[-1] if self._stamps else None

    def _append(self, stamp_s: float, value: float) -> bool:
        """Store a sample; False if not finite (ignored).

        A stamp not after the newest one means the clock restarted: the buffer starts over.
        """
        if not (math.isfinite(stamp_s) and math.isfinite(value)):
            return False
        if self._stamps and stamp_s <= self._stamps[-1]:
            self.clear()
        self._stamps.append(stamp_s)
        self._values.append(value)
        return True

    def covers(self, start_s: float, end_s: float) -> bool:
        """Whether the samples span ``[start_s, end_s]``."""
        return bool(self._stamps) and self._stamps[0] <= start_s and end_s <= self._stamps[-1]

    def _arrays(self) -> tuple[FloatArray, FloatArray]:
        return (
            np.fromiter(self._stamps, dtype=np.float64),
            np.fromiter(self._values, dtype=np.float64),
        )

    def discard_before(self, stamp_s: float) -> None:
        """Drop samples no longer needed for intervals starting at ``stamp_s`` or later."""
        while len(self._stamps) > 1 and self._stamps[1] <= stamp_s:
            self._stamps.popleft()
            self._values.popleft()


class GyroIntegrator(_StampedTrack):
    """Time-stamped z-gyro rates, integrated into heading changes over any covered interval.

    The rate is taken as linear between samples, so the integral over an interval whose ends are
    sample stamps is the trapezoid rule; ends between samples are interpolated.

    Args:
        max_samples: Samples kept at most (the oldest go first).
    """

    def add(self, stamp_s: float, rate_rad_s: float) -> bool:
        """Add a sample of the z angular velocity.

        Args:
            stamp_s: Time of the sample, s.
            rate_rad_s: Angular velocity about z, rad/s.

        Returns:
            False if the sample was not finite (ignored). A stamp not after the newest one
            means the clock restarted: the buffer starts over from this sample.
        """
        return self._append(stamp_s, rate_rad_s)

    def increment(self, start_s: float, end_s: float) -> float | None:
        """Heading change over ``[start_s, end_s]``, rad; None if the samples do not cover it."""
        if not self.covers(start_s, end_s) or end_s < start_s:
            return None
        stamps, rates = self._arrays()
        inside = stamps[(stamps > start_s) & (stamps < end_s)]
        t = np.concatenate(([start_s], inside, [end_s]))
        w = np.interp(t, stamps, rates)
        return float(np.sum(0.5 * (w[1:] + w[:-1]) * np.diff(t)))


class ImuYawTrack(_StampedTrack):
    """Time-stamped IMU orientation yaw, for heading changes over any covered interval.

    An IMU that fuses its gyro on board at a high rate (the OpenCR's filter, the simulator's
    orientation sensor) knows the heading change between two messages better than the trapezoid
    of two rate samples, which misses fast changes of the rate between them (a quick turn at
    the start of a run leaves ~0.5 deg at 50 Hz). Yaw is unwrapped as it comes and interpolated
    linearly between samples.

    Args:
        max_samples: Samples kept at most (the oldest go first).
    """

    def add(self, stamp_s: float, yaw_rad: float) -> bool:
        """Add an orientation yaw sample (rad); False if not finite (ignored).

        A stamp not after the newest one means the clock restarted: the buffer starts over.
        """
        restarted = bool(self._stamps) and math.isfinite(stamp_s) and stamp_s <= self._stamps[-1]
        if self._values and not restarted and math.isfinite(yaw_rad):
            last = self._values[-1]
            yaw_rad = last + math.remainder(yaw_rad - last, 2.0 * math.pi)
        return self._append(stamp_s, yaw_rad)

    def increment(self, start_s: float, end_s: float) -> float | None:
        """Heading change over ``[start_s, end_s]``, rad; None if the samples do not cover it."""
        if not self.covers(start_s, end_s) or end_s < start_s:
            return None
        stamps, yaws = self._arrays()
        ends = np.interp([start_s, end_s], stamps, yaws)
        return float(ends[1] - ends[0])


class HeadingSource(enum.Enum):
    """Where the heading change of an odometry sample came from."""

    GYRO = "gyro"
    """The IMU: its gyro rate or its orientation, whichever track the odometry was given."""
    WHEELS = "wheels"


@dataclass(frozen=True)
class OdometrySample:
    """One processed wheel sample, as it should be published.

    Attributes:
        stamp_s: Stamp of the wheel sample, s.
        result: What the odometry did with it.
        heading: Source of its heading change.
        pose: Pose after the sample.
        twist: Body twist ``(vx, vy, wz)``, m/s and rad/s, shape (3,).
        pose_covariance: Covariance of ``(x, y, yaw)``, shape (3, 3).
        twist_covariance: Covariance of the twist, shape (3, 3).
    """

    stamp_s: float
    result: OdometryUpdate
    heading: HeadingSource
    pose: Pose2D
    twist: FloatArray
    pose_covariance: FloatArray
    twist_covariance: FloatArray


class _Pending(NamedTuple):
    positions: FloatArray
    stamp_s: float
    arrived_s: float


class GyroWheelOdometry:
    """Wheel odometry with the heading from a z gyro, each wheel sample paired with its gyro data.

    A wheel sample at ``t_k`` is processed once the gyro samples reach ``t_k`` (the heading
    change over ``[t_{k-1}, t_k]`` is then their integral), so gyro data arriving just after the
    wheels' costs one message of latency and no accuracy. If no gyro sample reaching ``t_k`` has
    arrived within ``gyro_timeout_s`` of the wheel sample's arrival, the sample is processed with
    the wheels' heading and the gyro counts as lost: later samples go through at once with the
    wheels' heading until a gyro sample arrives again. So the output never stalls for longer than
    the time-out, and with the gyro arriving in time, the output depends only on the stamps and
    values, not on arrival times (a lockstep simulation stays deterministic).

    Args:
        odometry: The wheel odometry to drive (its calibration applies to the translation).
        track: Where heading changes come from: :class:`GyroIntegrator` (default; feed it with
            :meth:`on_gyro`) or :class:`ImuYawTrack` (feed it with :meth:`on_orientation`).
        gyro_timeout_s: Longest wait for the gyro, in the caller's clock of arrival (use a wall
            clock: simulated time stands still while a lockstep simulation waits), s.
        max_pending: Wheel samples held at most while waiting; an older one is then processed
            with the wheels' heading.
    """

    def __init__(
        self,
        odometry: WheelOdometry,
        *,
        gyro_timeout_s: float,
        track: GyroIntegrator | ImuYawTrack | None = None,
        max_pending: int = 10,
    ) -> None:
        if not (math.isfinite(gyro_timeout_s) and gyro_timeout_s > 0.0):
            msg = f"gyro_timeout_s must be > 0 s, got {gyro_timeout_s!r}"
            raise ValueError(msg)
        if max_pending < 1:
            msg = f"max_pending must be >= 1, got {max_pending!r}"
            raise ValueError(msg)
        self.odometry = odometry
        self.gyro = track if track is not None else GyroIntegrator()
        self.gyro_timeout_s = gyro_timeout_s
        self.max_pending = max_pending
        self.gyro_lost = False
        """True after a time-out, until the next gyro sample."""
        self.wheel_heading_count = 0
        """Samples processed with the wheels' heading since the first gyro sample."""
        self._pending: deque[_Pending] = deque()

    def reset(self, pose: Pose2D | None = None) -> None:
        """Reset the odometry to ``pose``; drop held wheel samples (the gyro data is kept)."""
        self.odometry.reset(pose)
        self._pending.clear()

    @property
    def pending_count(self) -> int:
        """Wheel samples waiting for the gyro."""
        return len(self._pending)

    def on_wheels(
        self, wheel_positions_rad: ArrayLike, stamp_s: float, *, now_s: float
    ) -> list[OdometrySample]:
        """Take a wheel sample; return the samples now processed (oldest first, maybe none)."""
        q = np.asarray(wheel_positions_rad, dtype=np.float64).reshape(4).copy()
        self._pending.append(_Pending(q, stamp_s, now_s))
        out: list[OdometrySample] = []
        while len(self._pending) > self.max_pending:
            out.append(self._forced(self._pending.popleft()))
        return out + self._drain()

    def on_gyro(self, stamp_s: float, rate_rad_s: float) -> list[OdometrySample]:
        """Take a z-gyro sample (rad/s); return the wheel samples it completes."""
        if not isinstance(self.gyro, GyroIntegrator):
            msg = "on_gyro needs a GyroIntegrator track; this odometry follows the orientation"
            raise TypeError(msg)
        return self._on_imu(stamp_s, rate_rad_s)

    def on_orientation(self, stamp_s: float, yaw_rad: float) -> list[OdometrySample]:
        """Take an IMU orientation yaw (rad); return the wheel samples it completes."""
        if not isinstance(self.gyro, ImuYawTrack):
            msg = "on_orientation needs an ImuYawTrack; this odometry integrates the gyro rate"
            raise TypeError(msg)
        return self._on_imu(stamp_s, yaw_rad)

    def _on_imu(self, stamp_s: float, value: float) -> list[OdometrySample]:
        if self.gyro.add(stamp_s, value):
            self.gyro_lost = False
        return self._drain()

    def poll(self, now_s: float) -> list[OdometrySample]:
        """Process the wheel samples that waited longer than the time-out (call it periodically)."""
        out: list[OdometrySample] = []
        while self._pending and now_s - self._pending[0].arrived_s >= self.gyro_timeout_s:
            self.gyro_lost = True
            out.append(self._forced(self._pending.popleft()))
        return out + self._drain()

    def _drain(self) -> list[OdometrySample]:
        out: list[OdometrySample] = []
        while self._pending:
            sample = self._process(self._pending[0], force=self.gyro_lost)
            if sample is None:
                break
            self._pending.popleft()
            out.append(sample)
        return out

    def _forced(self, pending: _Pending) -> OdometrySample:
        sample = self._process(pending, force=True)
        assert sample is not None  # a forced sample is always processed
        return sample

    def _process(self, pending: _Pending, *, force: bool) -> OdometrySample | None:
        start = self.odometry.last_stamp_s
        latest = self.gyro.latest_stamp_s
        increment = None
        if start is not None and pending.stamp_s > start:
            if latest is None or latest < pending.stamp_s:
                if not force:
                    return None  # the gyro may still come
            else:
                increment = self.gyro.increment(start, pending.stamp_s)
        result = self.odometry.update(
            pending.positions, pending.stamp_s, yaw_increment_rad=increment
        )
        if result is OdometryUpdate.UPDATED or result is OdometryUpdate.INITIALIZED:
            self.gyro.discard_before(pending.stamp_s)
        heading = HeadingSource.GYRO if increment is not None else HeadingSource.WHEELS
        if result is OdometryUpdate.UPDATED and increment is None and latest is not None:
            self.wheel_heading_count += 1
        return self.odometry.sample(pending.stamp_s, result, heading)
