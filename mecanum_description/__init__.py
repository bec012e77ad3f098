"""The robot description: robot.yaml, the xacro/URDF it feeds, and the suite's interface contract.

The bottom of the package graph (with :mod:`mecanum_kinematics`): pure Python (PyYAML, xacro), no
rclpy. Every robot number (geometry, servo, speed limits) is read from here; the topic names,
message types and QoS of the ROS graph are stated once in :mod:`mecanum_description.interfaces`.
"""

from __future__ import annotations

from mecanum_description.errors import DescriptionError, MecanumError, RobotConfigError, UrdfError
from mecanum_description.robot import (
    DEFAULT_ROBOT,
    DEFAULT_ROBOT_CONFIG,
    DEFAULT_XACRO,
    ChassisConfig,
    ImuConfig,
    LimitsConfig,
    OdometryConfig,
    RobotConfig,
    RollerConfig,
    ServoConfig,
    SimulationConfig,
    WheelConfig,
    load_robot_config,
)
from mecanum_description.urdf import robot_urdf, urdf_text

__all__ = [
    "DEFAULT_ROBOT",
    "DEFAULT_ROBOT_CONFIG",
    "DEFAULT_XACRO",
    "ChassisConfig",
    "DescriptionError",
    "ImuConfig",
    "LimitsConfig",
    "MecanumError",
    "OdometryConfig",
    "RobotConfig",
    "RobotConfigError",
    "RollerConfig",
    "ServoConfig",
    "SimulationConfig",
    "UrdfError",
    "WheelConfig",
    "load_robot_config",
    "robot_urdf",
    "urdf_text",
]
