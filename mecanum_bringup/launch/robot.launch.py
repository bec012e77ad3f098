"""ROS 2 launch file: the real robot (OpenCR over USB) following a trajectory, recorded to a bag.

For a Raspberry Pi with ROS 2 Jazzy, after ``colcon build`` (see docs/ros.md)::

    ros2 launch mecanum_bringup robot.launch.py port:=/dev/ttyACM0 trajectory:=square

Starts ``mecanum_hw`` (the OpenCR driver), ``mecanum_drive`` (wheel commands and wheel
odometry), ``trajectory_tracker`` on wheel odometry (``/odom``: the real robot has no ground
truth) and, with ``record:=true`` (the default), ``mecanum_record``. Give ``start:=false`` to
bring up the driver and the drive only (e.g. to drive the robot with ``mecanum_teleop``). With
the tracker, the launch ends by itself when the trajectory is done (status 0, bag closed); an
aborted run ends it with status 1.

The node parameters are those of ``mecanum-bringup hw`` (``mecanum_bringup.run_plan``): the wheel
radius and spacing from the URDF, the servo limits and odometry calibration from the robot YAML.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from mecanum_bringup.launch_support import end_with, tracker_overrides
from mecanum_bringup.run_plan import HwRunOptions, plan_hw_run
from mecanum_description import DEFAULT_ROBOT_CONFIG
from mecanum_description.dds import profile_environment
from mecanum_hw.driver import HW_PARAMS

# Launch arguments: name, default, description.
ARGUMENTS = (
    ("port", "/dev/ttyACM0", "serial port of the OpenCR board"),
    ("baud_rate", "1000000", "serial baud rate"),
    ("trajectory", "lemniscate", "lemniscate, circle or square"),
    ("heading", "fixed", "fixed or tangent"),
    ("laps", "1", "laps of the trajectory"),
    ("start", "true", "start the trajectory tracker"),
    ("rate", "50.0", "control rate of the tracker and the drive, Hz"),
    ("poll_rate", "100.0", "serial poll rate of mecanum_hw, Hz"),
    ("config", "", "robot YAML (default: mecanum_description's config/robot.yaml)"),
    ("tracker_params", "", "YAML mapping of extra trajectory_tracker parameters (e.g. peak_speed)"),
    ("record", "true", "record the run to a bag with mecanum_record"),
    ("bag", "", "bag directory (default: ./mecanum_<UTC date-time>)"),
)


def _true(text: str) -> bool:
    return text.strip().lower() in ("1", "true", "yes", "on")


def _nodes(context: Any) -> list[Any]:
    def arg(name: str) -> str:
        return str(LaunchConfiguration(name).perform(context))

    config = Path(arg("config") or DEFAULT_ROBOT_CONFIG)
    options = HwRunOptions(
        trajectory=arg("trajectory"),
        heading=arg("heading"),
        port=arg("port"),
        laps=int(arg("laps")),
        rate_hz=float(arg("rate")),
        poll_rate_hz=float(arg("poll_rate")),
        config_path=config.resolve(),
        tracker_overrides=tracker_overrides(arg("tracker_params")),
    )
    # The same parameters as `mecanum-bringup hw` (one plan for both; see run_plan.py).
    params = plan_hw_run(options, hw_specs=HW_PARAMS)
    params["mecanum_hw"]["baud_rate"] = int(arg("baud_rate"))
    nodes = [
        Node(
            package="mecanum_hw",
            executable="mecanum_hw",
            name="mecanum_hw",
            output="screen",
            parameters=[params["mecanum_hw"]],
        ),
        Node(
            package="mecanum_kinematics",
            executable="mecanum_drive",
            name="mecanum_drive",
            output="screen",
            parameters=[params["mecanum_drive"]],
        ),
    ]
    if _true(arg("start")):
        # The tracker exits when the trajectory is done (or aborted); the launch ends with it.
        tracker = Node(
            package="mecanum_trajectory",
            executable="trajectory_tracker",
            name="trajectory_tracker",
            output="screen",
            parameters=[{**params["trajectory_tracker"], "exit_when_done": True}],
        )
        nodes += [tracker, end_with(tracker)]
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
    # The suite's Fast DDS profile (short heartbeats), unless the user set a profile file.
    return LaunchDescription(
        [
            *(SetEnvironmentVariable(k, v) for k, v in profile_environment().items()),
            *(DeclareLaunchArgument(n, default_value=d, description=t) for n, d, t in ARGUMENTS),
            OpaqueFunction(function=_nodes),
        ]
    )
