"""The one interface of every odometry ``mecanum_drive`` can publish, and the samples it trades.

The drive node feeds an :class:`OdometryEstimator` joint states and IMU messages (as core types)
and publishes what comes back; it does not know whether the heading comes from the wheels, the
gyro, or a filter. Implementations: :class:`~mecanum_kinematics.wheel_odometry.WheelOdometry`
(wheels only) and :class:`~mecanum_kinematics.heading.GyroWheelOdometry` (wheels with the IMU's
heading).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_kinematics.pose import Pose2D

FloatArray = NDArray[np.float64]


class OdometryUpdate(enum.Enum):
    """What an odometry did with a wheel sample."""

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

    @property
    def skipped(self) -> bool:
        """True when the sample did not advance the pose for a reason worth a warning."""
        return self not in (OdometryUpdate.UPDATED, OdometryUpdate.INITIALIZED)


class HeadingSource(enum.Enum):
    """Where the heading change of an odometry sample came from."""

    GYRO = "gyro"
    """The IMU: its gyro rate or its orientation (or a filter that used them)."""
    WHEELS = "wheels"


class ImuSample(NamedTuple):
    """One IMU message, as the odometry sees it.

    Attributes:
        stamp_s: Time of the measurement, s.
        gyro_z_rad_s: Angular velocity about z, rad/s (NaN if the message had none).
        yaw_rad: Heading of the IMU's own orientation estimate, rad; None when the IMU gives no
            orientation (``orientation_covariance[0] == -1`` in ``sensor_msgs/Imu``).
    """

    stamp_s: float
    gyro_z_rad_s: float
    yaw_rad: float | None = None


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

    @classmethod
    def of(
        cls,
        state: PlanarEstimate,
        stamp_s: float,
        result: OdometryUpdate,
        heading: HeadingSource | None = None,
    ) -> OdometrySample:
        """The current estimate of a wheel odometry or a fusion filter, as a sample."""
        return cls(
            stamp_s=stamp_s,
            result=result,
            heading=heading if heading is not None else HeadingSource.WHEELS,
            pose=state.pose,
            twist=state.twist,
            pose_covariance=state.pose_covariance,
            twist_covariance=state.twist_covariance,
        )


class PlanarEstimate(Protocol):
    """A planar pose and body twist with their covariances (what a sample is made of)."""

    @property
    def pose(self) -> Pose2D:
        """The pose."""

    @property
    def twist(self) -> FloatArray:
        """Body twist ``(vx, vy, wz)``, shape (3,)."""

    @property
    def pose_covariance(self) -> FloatArray:
        """Covariance of ``(x, y, yaw)``, shape (3, 3)."""

    @property
    def twist_covariance(self) -> FloatArray:
        """Covariance of the twist, shape (3, 3)."""


class OdometryEstimator(Protocol):
    """An odometry the drive node can run: wheel samples and IMU samples in, samples out.

    Every method returns the samples it completed, oldest first (maybe none): an estimator
    may hold a wheel sample until the IMU data covering it has arrived.
    """

    @property
    def imu_timeout_s(self) -> float | None:
        """Longest wall-clock wait for the IMU before going on without it, s; None: no IMU used."""
        ...

    def on_wheels(
        self, wheel_positions_rad: ArrayLike, stamp_s: float, *, now_s: float
    ) -> list[OdometrySample]:
        """Take continuous wheel angles (rad, FL FR RL RR) measured at ``stamp_s``.

        ``now_s`` is the arrival time on a wall clock (for IMU time-outs).
        """
        ...

    def on_imu(self, sample: ImuSample, *, now_s: float) -> list[OdometrySample]:
        """Take an IMU sample arriving at wall-clock ``now_s``."""
        ...

    def poll(self, now_s: float) -> list[OdometrySample]:
        """Give up waiting for IMU data that is overdue at wall-clock ``now_s``."""
        ...

    def reset(self, pose: Pose2D | None = None) -> None:
        """Restart at ``pose`` (default: the origin) with zero uncertainty."""
        ...

    def take_warnings(self) -> list[str]:
        """Warnings since the last call (IMU lost, bad IMU data), for the node's log."""
        ...
