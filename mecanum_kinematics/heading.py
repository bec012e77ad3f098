"""Heading fusion: wheel odometry with its heading change taken from the IMU.

:class:`GyroIntegrator` integrates the z gyro's rate by stamps; :class:`ImuYawTrack` follows the
IMU's own orientation. :class:`GyroWheelOdometry` pairs each wheel sample with the IMU samples
covering it and runs :class:`~mecanum_kinematics.wheel_odometry.WheelOdometry` with that heading
change. It is an :class:`~mecanum_kinematics.estimator.OdometryEstimator`.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections import deque
from itertools import islice
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_kinematics.estimator import (
    HeadingSource,
    ImuSample,
    OdometrySample,
    OdometryUpdate,
)
from mecanum_kinematics.pose import Pose2D

FloatArray = NDArray[np.float64]


class SteppedOdometry(Protocol):
    """An odometry advanced one wheel sample at a time, optionally with the IMU's heading change.

    Met by :class:`~mecanum_kinematics.wheel_odometry.WheelOdometry` and
    :class:`~mecanum_kinematics.fusion.FusionFilter`; :class:`GyroWheelOdometry` drives either.
    """

    @property
    def last_stamp_s(self) -> float | None:
        """Stamp of the last accepted wheel sample, s."""
        ...

    @property
    def pose(self) -> Pose2D:
        """Current pose."""
        ...

    @property
    def pose_covariance(self) -> FloatArray:
        """Covariance of ``(x, y, yaw)``, shape (3, 3)."""
        ...

    def update(
        self,
        wheel_positions_rad: ArrayLike,
        stamp_s: float,
        *,
        yaw_increment_rad: float | None = None,
    ) -> OdometryUpdate:
        """Advance with a wheel sample and the heading change over it (None: not known)."""
        ...

    def sample(
        self, stamp_s: float, result: OdometryUpdate, heading: HeadingSource | None = None
    ) -> OdometrySample:
        """The current state as a sample to publish."""
        ...

    def reset(self, pose: Pose2D | None = None) -> None:
        """Restart at ``pose``."""
        ...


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

    def _value_at(self, stamp_s: float) -> float:
        """The value at a covered stamp, linear between samples (``np.interp``'s formula).

        Plain floats over the few samples kept: numpy's per-call overhead would cost more.
        """
        stamps, values = self._stamps, self._values
        j = bisect_right(stamps, stamp_s) - 1  # stamps[j] <= stamp_s < stamps[j + 1]
        if j == len(stamps) - 1 or stamps[j] == stamp_s:
            return values[j]
        slope = (values[j + 1] - values[j]) / (stamps[j + 1] - stamps[j])
        return slope * (stamp_s - stamps[j]) + values[j]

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
        # The samples strictly inside the interval, between its two interpolated ends.
        inside = islice(
            zip(self._stamps, self._values, strict=True),
            bisect_right(self._stamps, start_s),
            None,
        )
        t0, w0 = start_s, self._value_at(start_s)
        total = 0.0
        for t1, w1 in inside:
            if t1 >= end_s:
                break
            total += 0.5 * (w1 + w0) * (t1 - t0)
            t0, w0 = t1, w1
        return total + 0.5 * (self._value_at(end_s) + w0) * (end_s - t0)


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
        return self._value_at(end_s) - self._value_at(start_s)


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
        odometry: The odometry to drive: :class:`~mecanum_kinematics.wheel_odometry.WheelOdometry`
            (its calibration applies to the translation) or a fusion filter.
        track: Where heading changes come from: :class:`GyroIntegrator` (default; feed it with
            :meth:`on_gyro`) or :class:`ImuYawTrack` (feed it with :meth:`on_orientation`).
        gyro_timeout_s: Longest wait for the gyro, in the caller's clock of arrival (use a wall
            clock: simulated time stands still while a lockstep simulation waits), s.
        max_pending: Wheel samples held at most while waiting; an older one is then processed
            with the wheels' heading.
    """

    def __init__(
        self,
        odometry: SteppedOdometry,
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
        self._warnings: list[str] = []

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

    def on_imu(self, sample: ImuSample, *, now_s: float) -> list[OdometrySample]:
        """Take an IMU sample: its yaw for an :class:`ImuYawTrack`, else its gyro rate.

        An IMU without orientation feeding an :class:`ImuYawTrack` is ignored (with a warning):
        the heading then comes from the wheels after the time-out.
        """
        del now_s
        if isinstance(self.gyro, ImuYawTrack):
            if sample.yaw_rad is None:
                self._warn("the IMU gives no orientation; imu_heading 'orientation' needs one")
                return self._drain()
            return self._on_imu(sample.stamp_s, sample.yaw_rad)
        return self._on_imu(sample.stamp_s, sample.gyro_z_rad_s)

    @property
    def imu_timeout_s(self) -> float | None:
        """The longest wait for the IMU, s (``gyro_timeout_s``)."""
        return self.gyro_timeout_s

    def take_warnings(self) -> list[str]:
        """Warnings since the last call (the IMU lost, an IMU without orientation)."""
        out, self._warnings = self._warnings, []
        return out

    def _warn(self, message: str) -> None:
        if message not in self._warnings:
            self._warnings.append(message)

    def _on_imu(self, stamp_s: float, value: float) -> list[OdometrySample]:
        if self.gyro.add(stamp_s, value):
            self.gyro_lost = False
        else:
            self._warn("IMU sample not finite: ignored")
        return self._drain()

    def poll(self, now_s: float) -> list[OdometrySample]:
        """Process the wheel samples that waited longer than the time-out (call it periodically)."""
        out: list[OdometrySample] = []
        while self._pending and now_s - self._pending[0].arrived_s >= self.gyro_timeout_s:
            if not self.gyro_lost:
                self._warn(
                    f"no IMU data for {self.gyro_timeout_s:g} s: "
                    "odometry heading from the wheels for now"
                )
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
