"""The mecanum_drive node with use_imu_heading, in-process over real DDS: gyro heading, time-out."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from mecanum_kinematics.noise import ImuNoise

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")

from helpers.ros import ros_harness
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState

from mecanum_description.interfaces import ODOM
from mecanum_kinematics import MecanumGeometry
from mecanum_kinematics.drive_node import MecanumDriveNode
from mecanum_kinematics.ros_convert import qos_profile, seconds_to_stamp, stamp_to_seconds

G = MecanumGeometry(0.04, 0.10, 0.12)
NAMES = ["wheel_fl_joint", "wheel_fr_joint", "wheel_rl_joint", "wheel_rr_joint"]


def node(h: Any, **values: Any) -> MecanumDriveNode:
    params = {"command_rate": 0.0, "use_imu_heading": True, **values}
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    return h.add(MecanumDriveNode(context=h.context, parameter_overrides=overrides))


class Probe:
    def __init__(self, h: Any, imu_topic: str = "/imu") -> None:
        self.node = h.node("probe")
        self.odom: list[Odometry] = []
        self.node.create_subscription(Odometry, "/odom", self.odom.append, qos_profile(ODOM.qos))
        self.joints = self.node.create_publisher(JointState, "/joint_states", 100)
        self.imu = self.node.create_publisher(Imu, imu_topic, 100)
        assert h.spin_until(
            lambda: (
                self.joints.get_subscription_count() > 0 and self.imu.get_subscription_count() > 0
            )
        )

    def wheels(self, t_s: float, positions: np.ndarray) -> None:
        msg = JointState(name=NAMES, position=[float(v) for v in positions])
        msg.header.stamp = seconds_to_stamp(t_s)
        self.joints.publish(msg)

    def gyro(self, t_s: float, rate_rad_s: float) -> None:
        msg = Imu()
        msg.header.stamp = seconds_to_stamp(t_s)
        msg.angular_velocity.z = rate_rad_s
        self.imu.publish(msg)


def yaw_of(msg: Odometry) -> float:
    q = msg.pose.pose.orientation
    return 2.0 * math.atan2(q.z, q.w)


def test_heading_comes_from_the_gyro_and_waits_for_it() -> None:
    with ros_harness() as h:
        node(h, odom_scale_x=0.9, imu_topic="/board/imu")
        probe = Probe(h, "/board/imu")
        # The wheels see a straight line; the gyro a 0.5 rad/s turn: odometry follows the gyro.
        w = G.wheel_speeds_from_twist([0.1, 0.0, 0.0])
        for k in range(26):
            t = 5.0 + 0.02 * k
            probe.wheels(t, w * 0.02 * k)  # wheels first, as the simulator publishes them
            if k > 0:  # the first sample is a baseline, published at once
                h.spin_for(0.05)
                assert len(probe.odom) == k, "published /odom before its gyro sample arrived"
            probe.gyro(t, 0.5)
            assert h.spin_until(lambda k=k: len(probe.odom) == k + 1)
        last = probe.odom[-1]
        assert stamp_to_seconds(last.header.stamp) == pytest.approx(5.5)
        assert yaw_of(last) == pytest.approx(0.25, abs=1e-9)
        assert last.twist.twist.angular.z == pytest.approx(0.5, abs=1e-9)
        assert last.twist.twist.linear.x == pytest.approx(0.09, abs=1e-9)  # odom_scale_x
        # Arc of radius 0.09 / 0.5 m through 0.25 rad.
        radius = 0.09 / 0.5
        assert last.pose.pose.position.x == pytest.approx(radius * math.sin(0.25), abs=1e-9)
        assert last.pose.pose.position.y == pytest.approx(radius * (1 - math.cos(0.25)), abs=1e-9)
        # The heading variance is the gyro's, not the wheels': its bias over 0.5 s, its scale
        # error over the 0.25 rad turned, its white noise and the rate wobble its 25 samples
        # alias.
        imu = ImuNoise()
        expected = (
            (imu.bias_std_rad_s * 0.5) ** 2
            + (imu.scale_std * 0.25) ** 2
            + imu.noise_density_rad_s_sqrt_hz**2 * 0.5
            + 25 * (imu.rate_alias_std_rad_s * 0.02) ** 2
        )
        assert last.pose.covariance[35] == pytest.approx(expected, rel=1e-3)


def test_without_the_gyro_odom_goes_on_with_the_wheels_heading_after_the_time_out() -> None:
    with ros_harness() as h:
        node(h, imu_timeout=0.2)
        probe = Probe(h)
        w = G.wheel_speeds_from_twist([0.0, 0.0, 1.0])
        probe.gyro(1.0, 1.0)
        probe.wheels(1.0, w * 0.0)
        assert h.spin_until(lambda: len(probe.odom) == 1)
        probe.wheels(1.1, w * 0.1)  # the gyro never reaches 1.1 s
        h.spin_for(0.1)
        assert len(probe.odom) == 1
        assert h.spin_until(lambda: len(probe.odom) == 2, timeout_s=2.0)
        assert yaw_of(probe.odom[-1]) == pytest.approx(0.1, abs=1e-9)  # from the wheels
        # Gyro lost: later samples are not held back.
        probe.wheels(1.2, w * 0.2)
        assert h.spin_until(lambda: len(probe.odom) == 3, timeout_s=0.15)
        assert yaw_of(probe.odom[-1]) == pytest.approx(0.2, abs=1e-9)


def test_heading_can_come_from_the_imu_orientation() -> None:
    with ros_harness() as h:
        node(h, imu_heading="orientation")
        probe = Probe(h)
        w = G.wheel_speeds_from_twist([0.1, 0.0, 0.0])
        for k in range(11):
            t = 2.0 + 0.02 * k
            yaw = 3.0 + 0.05 * k  # through +-pi
            msg = Imu()
            msg.header.stamp = seconds_to_stamp(t)
            msg.orientation.z, msg.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            msg.angular_velocity.z = 100.0  # ignored in this mode
            probe.imu.publish(msg)
            probe.wheels(t, w * 0.02 * k)
            assert h.spin_until(lambda k=k: len(probe.odom) == k + 1)
        assert yaw_of(probe.odom[-1]) == pytest.approx(0.5, abs=1e-9)
        assert probe.odom[-1].twist.twist.angular.z == pytest.approx(2.5, abs=1e-9)


def test_fused_odometry_on_odom_learns_the_gyro_bias_at_rest_and_publishes_its_covariance() -> None:
    with ros_harness() as h:
        node(h, use_imu_heading=False, odom_source="fused", imu_timeout=0.2)
        probe = Probe(h)
        bias = 0.01  # rad/s: the gyro says the standing robot turns
        for k in range(101):
            t = 3.0 + 0.02 * k
            probe.gyro(t, bias)
            probe.wheels(t, np.zeros(4))
            assert h.spin_until(lambda k=k: len(probe.odom) == k + 1)
        last = probe.odom[-1]
        # The wheels hold still, so the filter puts the gyro's rate down to its bias.
        assert abs(yaw_of(last)) < 0.1 * bias * 2.0
        pose_cov = np.array(last.pose.covariance).reshape(6, 6)
        twist_cov = np.array(last.twist.covariance).reshape(6, 6)
        assert pose_cov[5, 5] > 0.0 and twist_cov[0, 0] > 0.0 and twist_cov[5, 5] > 0.0
        assert np.allclose(pose_cov, pose_cov.T) and np.allclose(twist_cov, twist_cov.T)
        # The IMU stops: /odom goes on from the wheels after the time-out.
        probe.wheels(5.1, np.zeros(4))
        assert h.spin_until(lambda: len(probe.odom) == 102, timeout_s=2.0)
