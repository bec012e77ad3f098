"""Odometry, one import away: the public names of the pose, wheel-odometry and heading modules.

The code lives in

- :mod:`mecanum_kinematics.pose`: :class:`Pose2D`, :func:`arc_displacement`;
- :mod:`mecanum_kinematics.estimator`: the :class:`OdometryEstimator` protocol every odometry of
  the drive meets, and the samples it trades (:class:`ImuSample`, :class:`OdometrySample`);
- :mod:`mecanum_kinematics.wheel_odometry`: :class:`WheelOdometry` (the wheels alone), its noise
  model and calibration;
- :mod:`mecanum_kinematics.heading`: the IMU heading (:class:`GyroWheelOdometry`).

See ``docs/odometry.md``.
"""

from __future__ import annotations

from mecanum_kinematics.estimator import (
    HeadingSource,
    ImuSample,
    OdometryEstimator,
    OdometrySample,
    OdometryUpdate,
)
from mecanum_kinematics.heading import GyroIntegrator, GyroWheelOdometry, ImuYawTrack
from mecanum_kinematics.noise import ImuNoise, OdometryNoise
from mecanum_kinematics.pose import Pose2D, arc_displacement
from mecanum_kinematics.wheel_odometry import OdometryCalibration, WheelOdometry

__all__ = [
    "GyroIntegrator",
    "GyroWheelOdometry",
    "HeadingSource",
    "ImuNoise",
    "ImuSample",
    "ImuYawTrack",
    "OdometryCalibration",
    "OdometryEstimator",
    "OdometryNoise",
    "OdometrySample",
    "OdometryUpdate",
    "Pose2D",
    "WheelOdometry",
    "arc_displacement",
]
