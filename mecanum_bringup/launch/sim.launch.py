"""ROS 2 launch file: the simulated robot following a trajectory, recorded to a bag.

For a full ROS 2 Jazzy install, after ``colcon build`` (see docs/ros.md)::

    ros2 launch mecanum_bringup sim.launch.py trajectory:=circle heading:=tangent lockstep:=true

Starts ``mecanum_sim`` (MuJoCo), ``mecanum_drive``, ``trajectory_tracker`` and, with
``record:=true`` (the default), ``mecanum_record``. The same graph as ``mecanum-bringup sim``,
without its progress bar and analysis: run ``mecanum-analyze BAG`` afterwards. The launch ends by
itself when the trajectory is done (status 0, bag closed); an aborted run ends it with status 1.

The node parameters are those of ``mecanum-bringup sim`` (``mecanum_bringup.run_plan``): the
wheel radius and spacing come from the URDF the simulator is built from, so the controller and the
simulated robot always share one geometry.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from mecanum_bringup.launch_support import end_with, tracker_overrides
from mecanum_bringup.run_plan import OdomSource, SimRunOptions, plan_sim_run
from mecanum_description import DEFAULT_ROBOT_CONFIG
from mecanum_description.dds import profile_environment
from mecanum_sim.stepper import SIM_PARAMS

# Launch arguments: name, default, description.
ARGUMENTS = (
    ("trajectory", "lemniscate", "lemniscate, circle or square"),
    ("heading", "fixed", "fixed or tangent"),
    ("laps", "1", "laps of the trajectory"),
    ("odom", "ground-truth", "odometry the tracker follows: ground-truth, wheel or fused"),
    ("lockstep", "false", "true: as fast as possible, reproducible; false: paced"),
    ("real_time_factor", "1.0", "pace of the simulation when not in lockstep"),
    ("rate", "50.0", "state and control rate, Hz"),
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
    options = SimRunOptions(
        trajectory=arg("trajectory"),
        heading=arg("heading"),
        odom=OdomSource(arg("odom")),
        lockstep=_true(arg("lockstep")),
        real_time_factor=float(arg("real_time_factor")),
        laps=int(arg("laps")),
        rate_hz=float(arg("rate")),
        config_path=config.resolve(),
        tracker_overrides=tracker_overrides(arg("tracker_params")),
    )
    # The same parameters as `mecanum-bringup sim` (one plan for both; see run_plan.py).
    params = plan_sim_run(options, sim_specs=SIM_PARAMS)
    sim_time = {"use_sim_time": True}
    # The tracker exits when the trajectory is done (or aborted); the launch ends with it.
    tracker = Node(
        package="mecanum_trajectory",
        executable="trajectory_tracker",
        name="trajectory_tracker",
        output="screen",
        parameters=[{**params["trajectory_tracker"], **sim_time, "exit_when_done": True}],
    )
    nodes = [
        Node(
            package="mecanum_sim",
            executable="mecanum_sim",
            name="mecanum_sim",
            output="screen",
            parameters=[params["mecanum_sim"]],
        ),
        Node(
            package="mecanum_kinematics",
            executable="mecanum_drive",
            name="mecanum_drive",
            output="screen",
            parameters=[{**params["mecanum_drive"], **sim_time}],
        ),
        tracker,
        end_with(tracker),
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
    # The suite's Fast DDS profile (short heartbeats), unless the user set a profile file.
    return LaunchDescription(
        [
            *(SetEnvironmentVariable(k, v) for k, v in profile_environment().items()),
            *(DeclareLaunchArgument(n, default_value=d, description=t) for n, d, t in ARGUMENTS),
            OpaqueFunction(function=_nodes),
        ]
    )
