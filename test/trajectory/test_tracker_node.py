"""The trajectory_tracker node in-process over DDS, against a kinematic robot node."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from geometry_msgs.msg import Twist, TwistStamped
from helpers.ros import ros_harness
from nav_msgs.msg import Odometry, Path
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import String

from mecanum_description.errors import MecanumError
from mecanum_description.interfaces import CMD_VEL
from mecanum_kinematics import MecanumGeometry
from mecanum_kinematics.ros_convert import (
    fill_odometry,
    qos_profile,
    seconds_to_stamp,
    stamp_to_seconds,
)
from mecanum_trajectory.closed_loop import KinematicPlant
from mecanum_trajectory.tracker_node import TrajectoryTrackerNode

pytestmark = pytest.mark.ros

SHORT = {"trajectory": "circle", "circle_radius": 0.1, "ramp_time": 0.5, "start_delay": 0.2}


def params(**values):
    return [Parameter(k, value=v) for k, v in {**SHORT, **values}.items()]


def test_follows_a_circle_against_a_kinematic_robot_and_reports_done():
    with ros_harness() as ros:
        tracker = ros.add(TrajectoryTrackerNode(context=ros.context, parameter_overrides=params()))
        robot = ros.node("robot")
        plant = KinematicPlant(MecanumGeometry(0.04, 0.10, 0.12))
        odom_pub = robot.create_publisher(Odometry, "/odom", 10)
        state = {"twist": np.zeros(3)}
        robot.create_subscription(
            Twist,
            "/cmd_vel",
            lambda m: state.update(twist=np.array([m.linear.x, m.linear.y, m.angular.z])),
            10,
        )

        def tick():
            plant.step(plant.geometry.wheel_speeds_from_twist(state["twist"]), 0.02)
            stamp = robot.get_clock().now().to_msg()
            odom_pub.publish(
                fill_odometry(
                    Odometry(),
                    stamp=stamp,
                    frame_id="odom",
                    child_frame_id="base_link",
                    pose_xyyaw=plant.pose,
                    twist_body=[0, 0, 0],
                )
            )

        robot.create_timer(0.02, tick)
        statuses, references, paths = [], [], []
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        robot.create_subscription(
            String, "/trajectory/status", lambda m: statuses.append(json.loads(m.data)), latched
        )
        robot.create_subscription(Odometry, "/trajectory/reference", references.append, 10)
        robot.create_subscription(Path, "/trajectory/path", paths.append, latched)
        assert ros.spin_until(lambda: tracker.done, timeout_s=30.0)
        ros.spin_for(0.3)
        states = [s["state"] for s in statuses]
        assert states[0] == "waiting" and "running" in states and states[-1] == "done"
        final = statuses[-1]
        assert final["progress"] == 1.0 and final["trajectory"] == "circle"
        assert 0.0 < final["max_error_m"] < 0.02
        assert tracker.done_future.result() == "done"
        assert paths and len(paths[0].poses) > 10 and paths[0].header.frame_id == "odom"
        assert references and references[0].child_frame_id == "base_link_reference"
        radius = [
            math.hypot(r.pose.pose.position.x, r.pose.pose.position.y + 0.1) for r in references
        ]
        np.testing.assert_allclose(radius, 0.1, atol=1e-9)  # desired poses lie on the circle
        end = plant.pose
        assert math.hypot(end.x, end.y) < 0.02  # one lap brings the robot back


def test_lockstep_one_stamped_command_per_odometry_message():
    with ros_harness() as ros:
        ros.add(
            TrajectoryTrackerNode(
                context=ros.context,
                parameter_overrides=params(
                    command_on_odometry=True,
                    use_stamped_cmd_vel=True,
                    start_delay=0.0,
                    odom_topic="/ground_truth/odom",
                    odom_timeout=30.0,
                ),
            )
        )
        helper = ros.node("helper")
        odom_pub = helper.create_publisher(Odometry, "/ground_truth/odom", 10)
        commands = []
        helper.create_subscription(
            TwistStamped, "/cmd_vel", commands.append, qos_profile(CMD_VEL.qos)
        )
        ros.spin_for(0.3)
        assert commands == []  # nothing is commanded before the first odometry
        stamps = [5.0 + 0.01 * k for k in range(20)]
        for k, t in enumerate(stamps):
            odom_pub.publish(
                fill_odometry(
                    Odometry(),
                    stamp=seconds_to_stamp(t),
                    frame_id="odom",
                    child_frame_id="base_link",
                    pose_xyyaw=[0, 0, 0],
                    twist_body=[0, 0, 0],
                )
            )
            assert ros.spin_until(lambda n=k + 1: len(commands) == n, timeout_s=5.0)
        ros.spin_for(0.3)
        assert [round(stamp_to_seconds(c.header.stamp), 6) for c in commands] == [
            round(t, 6) for t in stamps
        ]


def test_stops_the_robot_when_odometry_stops():
    with ros_harness() as ros:
        tracker = ros.add(
            TrajectoryTrackerNode(
                context=ros.context,
                parameter_overrides=params(
                    start_delay=0.0, odom_timeout=0.2, on_odometry_resume="abort"
                ),
            )
        )
        helper = ros.node("helper")
        odom_pub = helper.create_publisher(Odometry, "/odom", 10)
        commands = []
        helper.create_subscription(Twist, "/cmd_vel", commands.append, qos_profile(CMD_VEL.qos))
        for _ in range(15):
            odom_pub.publish(
                fill_odometry(
                    Odometry(),
                    stamp=helper.get_clock().now().to_msg(),
                    frame_id="odom",
                    child_frame_id="base_link",
                    pose_xyyaw=[0, 0, 0],
                    twist_body=[0, 0, 0],
                )
            )
            ros.spin_for(0.02)
        assert tracker.core.state.value == "running"
        ros.spin_for(0.6)
        last = commands[-1]
        assert (last.linear.x, last.linear.y, last.angular.z) == (0.0, 0.0, 0.0)
        odom_pub.publish(
            fill_odometry(
                Odometry(),
                stamp=helper.get_clock().now().to_msg(),
                frame_id="odom",
                child_frame_id="base_link",
                pose_xyyaw=[0, 0, 0],
                twist_body=[0, 0, 0],
            )
        )
        assert ros.spin_until(lambda: tracker.done, timeout_s=5.0)
        assert tracker.done_future.result() == "aborted"


def test_a_recorder_alone_does_not_start_the_run_a_drive_does():
    """The start waits for a subscriber that acts on /cmd_vel: a recorder on the PC matches at
    once and acknowledges, while the robot's drive across the link may not hear the tracker
    yet; starting then leaves the robot a second behind a moving reference (issue 19)."""
    with ros_harness() as ros:
        tracker = ros.add(TrajectoryTrackerNode(context=ros.context, parameter_overrides=params()))
        sim = ros.node("sim")
        odom_pub = sim.create_publisher(Odometry, "/odom", 10)
        recorded, driven = [], []
        recorder = ros.node("mecanum_record")
        recorder.create_subscription(Twist, "/cmd_vel", recorded.append, qos_profile(CMD_VEL.qos))

        def publish_odometry():
            odom_pub.publish(
                fill_odometry(
                    Odometry(),
                    stamp=sim.get_clock().now().to_msg(),
                    frame_id="odom",
                    child_frame_id="base_link",
                    pose_xyyaw=[0, 0, 0],
                    twist_body=[0, 0, 0],
                )
            )

        sim.create_timer(0.02, publish_odometry)
        ros.spin_for(2.0)
        assert not tracker.core.has_odometry, "started with only a recorder listening"
        assert recorded == [], "commanded with only a recorder listening"
        drive = ros.node("mecanum_drive")
        drive.create_subscription(Twist, "/cmd_vel", driven.append, qos_profile(CMD_VEL.qos))
        assert ros.spin_until(lambda: tracker.core.has_odometry, timeout_s=10.0)
        assert ros.spin_until(lambda: bool(driven), timeout_s=5.0), "the drive never heard us"
        assert ros.spin_until(lambda: tracker.core.state.value == "running", timeout_s=10.0)


def test_bad_parameter_fails_at_start_up_with_a_clear_message():
    with ros_harness() as ros, pytest.raises(MecanumError, match="unknown trajectory 'eight'"):
        TrajectoryTrackerNode(context=ros.context, parameter_overrides=params(trajectory="eight"))
    with ros_harness() as ros, pytest.raises(MecanumError, match="parameter 'heading'"):
        TrajectoryTrackerNode(context=ros.context, parameter_overrides=params(heading="sideways"))


def run_tracker_process(*params, timeout_s=60.0):
    # The module's __main__ is the console script's main().
    command = [sys.executable, "-m", "mecanum_trajectory.tracker_node", "--ros-args"]
    command += [a for p in params for a in ("-p", p)]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout_s, check=False)


def test_process_bad_config_is_one_line_and_exit_1():
    result = run_tracker_process("trajectory:=eight")
    assert result.returncode == 1
    assert "error: unknown trajectory 'eight'" in result.stderr
    assert "Traceback" not in result.stderr


def test_process_exits_when_no_odometry_arrives():
    result = run_tracker_process(
        "exit_when_done:=true", "first_odom_timeout:=0.5", "odom_topic:=/nowhere"
    )
    assert result.returncode == 2
    log = result.stdout + result.stderr
    assert "waiting for odometry on /nowhere" in log
    assert "no odometry on /nowhere within 0.5 s" in log


def test_pure_modules_do_not_import_rclpy():
    code = (
        "import sys, mecanum_trajectory, mecanum_trajectory.tracker,"
        " mecanum_trajectory.closed_loop; assert 'rclpy' not in sys.modules, 'rclpy imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
