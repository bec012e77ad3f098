"""Mecanum kinematics: wheel geometry, twist <-> wheel speeds, frame rotations, limits, odometry.

Pure numpy; no rclpy import anywhere in the package except the node adapters
(``drive_node``, ``ros_*``).
"""

from __future__ import annotations

from mecanum_description.errors import MecanumError
from mecanum_kinematics.errors import GeometryError, ParameterError
from mecanum_kinematics.frames import body_from_world, world_from_body, wrap_angle
from mecanum_kinematics.geometry import WHEEL_NAMES, MecanumGeometry
from mecanum_kinematics.odometry import OdometryNoise, OdometryUpdate, Pose2D, WheelOdometry

__all__ = [
    "WHEEL_NAMES",
    "GeometryError",
    "MecanumError",
    "MecanumGeometry",
    "OdometryNoise",
    "OdometryUpdate",
    "ParameterError",
    "Pose2D",
    "WheelOdometry",
    "body_from_world",
    "world_from_body",
    "wrap_angle",
]
