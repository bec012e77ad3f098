"""ROS 2 launch file: the real robot (OpenCR over USB) following a trajectory, recorded to a bag.

For a Raspberry Pi with ROS 2 Jazzy, after ``colcon build`` (see docs/ros.md)::

    ros2 launch mecanum_bringup robot.launch.py port:=/dev/ttyACM0 trajectory:=square

Starts ``mecanum_hw`` (the OpenCR driver), ``mecanum_drive`` (wheel commands and wheel
odometry), ``trajectory_tracker`` on wheel odometry (``/odom``: the real robot has no ground
truth) and, with ``record:=true`` (the default), ``mecanum_record``. Give ``start:=false`` to
bring up the driver and the drive only (e.g. to drive the robot with a teleop node on /cmd_vel).

The wheel radius and spacing come from the URDF (``description/mecanum.urdf.xacro`` expanded
with the robot YAML), the servo velocity limit from the robot YAML.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

import mecanum_bringup
from mecanum_bringup.robot_config import load_robot_config
from mecanum_kinematics.urdf import geometry_from_urdf, urdf_text

# Launch arguments: name, default, description.
ARGUMENTS = (
    ("port", "/dev/ttyACM0", "serial port of the OpenCR board"),
    ("baud_rate", "1000000", "serial baud rate"),
    ("trajectory", "lemniscate", "lemniscate, circle or square"),
    ("heading", "fixed", "fixed or tangent"),
    ("laps", "1", "laps of the trajectory"),
    ("start", "true", "start the trajectory tracker"),
    ("rate", "100.0", "driver poll and control rate, Hz"),
    ("config", "", "robot YAML (default: the package's config/robot.yaml)"),
    ("record", "true", "record the run to a bag with mecanum_record"),
    ("bag", "", "bag directory (default: ./mecanum_<UTC date-time>)"),
)

ROBOT_CONFIG = "config/robot.yaml"  # relative to the mecanum_bringup package
ROBOT_XACRO = "description/mecanum.urdf.xacro"


def _true(text: str) -> bool:
    return text.strip().lower() in ("1", "true", "yes", "on")


def _nodes(context: Any) -> list[Any]:
    def arg(name: str) -> str:
        return str(LaunchConfiguration(name).perform(context))

    package_dir = Path(mecanum_bringup.__file__).parent
    config = Path(arg("config") or package_dir / ROBOT_CONFIG).resolve()
    robot = load_robot_config(config)
    geometry = geometry_from_urdf(
        urdf_text(package_dir / ROBOT_XACRO, xacro_args={"config_file": str(config)})
    )
    rate_hz = float(arg("rate"))
    shapes = {
        "wheel_radius": geometry.wheel_radius,
        "lx": geometry.lx,
        "ly": geometry.ly,
        "max_wheel_speed": robot.servo.velocity_limit_rad_s,
    }
    nodes = [
        Node(
            package="mecanum_hw",
            executable="mecanum_hw",
            name="mecanum_hw",
            output="screen",
            parameters=[
                {
                    "port": arg("port"),
                    "baud_rate": int(arg("baud_rate")),
                    "rate": rate_hz,
                    "max_wheel_speed": robot.servo.velocity_limit_rad_s,
                }
            ],
        ),
        Node(
            package="mecanum_kinematics",
            executable="mecanum_drive",
            name="mecanum_drive",
            output="screen",
            parameters=[{**shapes, "use_stamped_cmd_vel": True, "command_rate": rate_hz}],
        ),
    ]
    if _true(arg("start")):
        nodes.append(
            Node(
                package="mecanum_trajectory",
                executable="trajectory_tracker",
                name="trajectory_tracker",
                output="screen",
                parameters=[
                    {
                        **shapes,
                        "trajectory": arg("trajectory"),
                        "heading": arg("heading"),
                        "laps": int(arg("laps")),
                        "odom_topic": "/odom",
                        "use_stamped_cmd_vel": True,
                        "control_rate": rate_hz,
                    }
                ],
            )
        )
    if _true(arg("record")):
        nodes.append(
            Node(
                package="mecanum_bringup",
                executable="mecanum_record",
                name="mecanum_record",
                output="screen",
                parameters=[{"output": arg("bag")}],
            )
        )
    return nodes


def generate_launch_description() -> LaunchDescription:
    """The launch description ``ros2 launch`` asks for."""
    return LaunchDescription(
        [
            *(DeclareLaunchArgument(n, default_value=d, description=t) for n, d, t in ARGUMENTS),
            OpaqueFunction(function=_nodes),
        ]
    )
