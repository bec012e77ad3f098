"""The tracker in the lockstep ROS chain: mecanum_sim -> mecanum_drive -> trajectory_tracker.

One command per ground-truth odometry message, stamped with its stamp; the simulator steps only
when the wheel command for its last state arrived, so the run is exact and reproducible.
"""

from __future__ import annotations

import json

import pytest
from helpers.ros import ros_harness
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import String

from mecanum_kinematics.drive_node import MecanumDriveNode
from mecanum_sim.sim_node import MecanumSimNode
from mecanum_trajectory.tracker_node import TrajectoryTrackerNode

pytestmark = pytest.mark.ros


def overrides(**values):
    return [Parameter(k, value=v) for k, v in values.items()]


def run_lockstep_circle():
    with ros_harness() as ros:
        sim = overrides(lockstep=True, publish_rate=50.0, lockstep_timeout=5.0)
        ros.add(MecanumSimNode(context=ros.context, parameter_overrides=sim))
        drive = overrides(
            use_sim_time=True, use_stamped_cmd_vel=True, command_rate=0.0, publish_tf=False
        )
        ros.add(MecanumDriveNode(context=ros.context, parameter_overrides=drive))
        tracker = ros.add(
            TrajectoryTrackerNode(
                context=ros.context,
                parameter_overrides=overrides(
                    use_sim_time=True, command_on_odometry=True, use_stamped_cmd_vel=True,
                    odom_topic="/ground_truth/odom", latency=0.0, trajectory="circle",
                    circle_radius=0.2, ramp_time=1.0, start_delay=0.2, odom_timeout=5.0,
                ),
            )
        )  # fmt: skip
        statuses = []
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        ros.node("watcher").create_subscription(
            String, "/trajectory/status", lambda m: statuses.append(json.loads(m.data)), latched
        )
        assert ros.spin_until(lambda: tracker.done, timeout_s=240.0), statuses[-1:]
        ros.spin_for(0.2)
        return statuses[-1]


def test_lockstep_circle_on_the_mujoco_sim_node_is_exact_and_reproducible():
    first = run_lockstep_circle()
    assert first["state"] == "done" and first["progress"] == 1.0
    # Fed the true pose in lockstep (no command latency): sub-millimetre, as in the bench.
    assert first["max_error_m"] < 1e-3
    assert first["mean_error_m"] < 0.3e-3
    second = run_lockstep_circle()
    # Same inputs, same run; only the wall-clock solve times differ.
    timing = {"controller_solve_p50_s", "controller_solve_p99_s"}
    assert {k: v for k, v in second.items() if k not in timing} == {
        k: v for k, v in first.items() if k not in timing
    }
