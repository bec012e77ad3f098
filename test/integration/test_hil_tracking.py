"""Hardware in the loop: trajectory_tracker drives a circle through mecanum_drive, mecanum_hw and
virtual_opencr; the wheel odometry from the simulated encoders follows the circle.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")

from helpers.ros import ros_harness
from helpers.virtual_opencr import VirtualOpenCR
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import String

from mecanum_description.interfaces import ODOM
from mecanum_hw.hw_node import MecanumHwNode
from mecanum_kinematics.drive_node import MecanumDriveNode
from mecanum_kinematics.ros_convert import qos_profile
from mecanum_trajectory.tracker_node import TrajectoryTrackerNode

RADIUS_M = 0.2


def overrides(**values: Any) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def test_wheel_odometry_follows_a_circle_run_by_the_tracker() -> None:
    board = VirtualOpenCR()
    try:
        with ros_harness() as h:
            h.add(MecanumHwNode(context=h.context, parameter_overrides=overrides(port=board.path)))
            h.add(
                MecanumDriveNode(context=h.context, parameter_overrides=overrides(publish_tf=False))
            )
            tracker = h.add(
                TrajectoryTrackerNode(
                    context=h.context,
                    parameter_overrides=overrides(
                        trajectory="circle",
                        circle_radius=RADIUS_M,
                        ramp_time=0.5,
                        start_delay=0.5,
                        odom_topic="/odom",
                    ),
                )
            )
            probe = h.node("probe")
            odom: list[Odometry] = []
            statuses: list[dict[str, Any]] = []
            probe.create_subscription(Odometry, "/odom", odom.append, qos_profile(ODOM.qos))
            latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
            probe.create_subscription(
                String, "/trajectory/status", lambda m: statuses.append(json.loads(m.data)), latched
            )
            assert h.spin_until(lambda: tracker.done, timeout_s=40.0), statuses[-1:]
            h.spin_for(0.2)
            final = statuses[-1]
            assert final["state"] == "done" and final["trajectory"] == "circle"
            # The tracker's own error figure, measured on the wheel odometry.
            assert final["max_error_m"] < 0.01, final
            xy = np.array([(m.pose.pose.position.x, m.pose.pose.position.y) for m in odom])
            # The thesis's circle starts at the robot and has its centre at (0, -r).
            radius = np.hypot(xy[:, 0], xy[:, 1] + RADIUS_M)
            moved = np.hypot(xy[:, 0], xy[:, 1]) > 0.05
            assert moved.sum() > 100
            np.testing.assert_allclose(radius[moved], RADIUS_M, atol=0.01)
            # The odometry went all the way round (it visited every quadrant of the circle) and
            # came back to the start.
            angles = np.arctan2(xy[moved, 1] + RADIUS_M, xy[moved, 0])
            assert len(np.unique(np.floor((angles + math.pi) / (math.pi / 2)))) == 4
            assert math.hypot(*xy[-1]) < 0.03
    finally:
        board.stop()
