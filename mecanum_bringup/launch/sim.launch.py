"""ROS 2 launch file: the simulated robot following a trajectory, recorded to a bag.

For a full ROS 2 Jazzy install, after ``colcon build`` (see docs/ros.md)::

    ros2 launch mecanum_bringup sim.launch.py trajectory:=circle heading:=tangent lockstep:=true

Starts ``mecanum_sim`` (MuJoCo), ``mecanum_drive``, ``trajectory_tracker`` and, with
``record:=true`` (the default), ``mecanum_record``. The same graph as ``mecanum-bringup sim``,
without its progress bar, automatic stop and analysis: run ``mecanum-analyze BAG`` afterwards.

The wheel radius and spacing given to the drive and the tracker are read from the URDF that the
simulator is built from (``description/mecanum.urdf.xacro`` expanded with the robot YAML), so the
controller and the simulated robot always share one geometry.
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
    ("trajectory", "lemniscate", "lemniscate, circle or square"),
    ("heading", "fixed", "fixed or tangent"),
    ("laps", "1", "laps of the trajectory"),
    ("odom", "ground-truth", "odometry the tracker follows: ground-truth or wheel"),
    ("lockstep", "false", "true: as fast as possible, reproducible; false: paced"),
    ("real_time_factor", "1.0", "pace of the simulation when not in lockstep"),
    ("rate", "100.0", "state and control rate, Hz"),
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
    lockstep = _true(arg("lockstep"))
    rate_hz = float(arg("rate"))
    odom_topic = "/odom" if arg("odom") == "wheel" else "/ground_truth/odom"
    shapes = {
        "wheel_radius": geometry.wheel_radius,
        "lx": geometry.lx,
        "ly": geometry.ly,
        "max_wheel_speed": robot.servo.velocity_limit_rad_s,
        "use_sim_time": True,
    }
    nodes = [
        Node(
            package="mecanum_sim",
            executable="mecanum_sim",
            name="mecanum_sim",
            output="screen",
            parameters=[
                {
                    "config_file": str(config),
                    "publish_rate": rate_hz,
                    "lockstep": lockstep,
                    "real_time_factor": float(arg("real_time_factor")),
                }
            ],
        ),
        Node(
            package="mecanum_kinematics",
            executable="mecanum_drive",
            name="mecanum_drive",
            output="screen",
            parameters=[
                {
                    **shapes,
                    "use_stamped_cmd_vel": True,
                    # In lockstep every command answers one state; repeats would be ignored.
                    "command_rate": 0.0 if lockstep else rate_hz,
                }
            ],
        ),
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
                    "odom_topic": odom_topic,
                    "use_stamped_cmd_vel": True,
                    "command_on_odometry": lockstep,
                    "control_rate": rate_hz,
                }
            ],
        ),
    ]
    if _true(arg("record")):
        nodes.append(
            Node(
                package="mecanum_bringup",
                executable="mecanum_record",
                name="mecanum_record",
                output="screen",
                parameters=[{"output": arg("bag"), "use_sim_time": True}],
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
