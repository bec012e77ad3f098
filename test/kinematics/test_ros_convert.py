"""The ROS conversion module: the one place the suite's messages are built and read."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sensor_msgs.msg import Imu

from mecanum_kinematics.estimator import (
    HeadingSource,
    ImuSample,
    OdometrySample,
    OdometryUpdate,
)
from mecanum_kinematics.pose import Pose2D
from mecanum_kinematics.ros_convert import (
    fill_imu,
    imu_sample_from_msg,
    odometry_from_sample,
    quaternion_from_yaw,
    seconds_to_stamp,
    stamp_to_seconds,
    transform_from_odometry,
    yaw_from_quaternion,
)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5, math.pi - 1e-9])
def test_yaw_survives_the_quaternion(yaw: float) -> None:
    q = quaternion_from_yaw(yaw)
    assert yaw_from_quaternion(q.x, q.y, q.z, q.w) == pytest.approx(yaw, abs=1e-12)


def test_an_odometry_sample_becomes_a_message_and_its_transform() -> None:
    cov = np.array([[1.0, 0.1, 0.2], [0.1, 2.0, 0.3], [0.2, 0.3, 3.0]])
    sample = OdometrySample(
        12.5,
        OdometryUpdate.UPDATED,
        HeadingSource.WHEELS,
        Pose2D(1.0, -2.0, 0.5),
        np.array([0.1, 0.2, 0.3]),
        cov,
        np.diag([4.0, 5.0, 6.0]),
    )
    odom = odometry_from_sample(sample, frame_id="odom", child_frame_id="base_link")
    assert stamp_to_seconds(odom.header.stamp) == 12.5
    assert (odom.pose.pose.position.x, odom.pose.pose.position.y) == (1.0, -2.0)
    pose_cov = np.array(odom.pose.covariance).reshape(6, 6)
    np.testing.assert_array_equal(pose_cov[np.ix_([0, 1, 5], [0, 1, 5])], cov)
    assert np.array(odom.twist.covariance).reshape(6, 6)[5, 5] == 6.0
    assert odom.twist.twist.linear.y == 0.2
    tf = transform_from_odometry(odom)
    assert (tf.header.frame_id, tf.child_frame_id) == ("odom", "base_link")
    assert tf.transform.translation.y == -2.0
    assert tf.transform.rotation == odom.pose.pose.orientation


def test_an_odometry_message_refilled_equals_a_new_one() -> None:
    def sample(stamp_s: float, pose: Pose2D, scale: float) -> OdometrySample:
        cov = scale * np.array([[1.0, 0.1, 0.2], [0.1, 2.0, 0.3], [0.2, 0.3, 3.0]])
        twist = scale * np.array([0.1, 0.2, 0.3])
        return OdometrySample(
            stamp_s, OdometryUpdate.UPDATED, HeadingSource.GYRO, pose, twist, cov, 2 * cov
        )

    frames = {"frame_id": "odom", "child_frame_id": "base_link"}
    reused = odometry_from_sample(sample(1.0, Pose2D(1.0, 2.0, 3.0), 1.0), **frames)
    second = sample(2.5, Pose2D(-1.0, 0.5, -0.2), 0.5)
    assert odometry_from_sample(second, **frames, msg=reused) is reused
    assert reused == odometry_from_sample(second, **frames)


def test_imu_message_round_trip_with_and_without_orientation() -> None:
    msg = fill_imu(
        Imu(),
        stamp=seconds_to_stamp(3.0),
        orientation_xyzw=[0.0, 0.0, math.sin(0.2), math.cos(0.2)],
        gyro_rad_s=[0.0, 0.0, 0.25],
        accel_m_s2=[0.0, 0.0, 9.81],
        orientation_var=1e-4,
        gyro_var=2e-6,
    )
    assert msg.angular_velocity_covariance[8] == 2e-6
    assert msg.orientation_covariance[0] == 1e-4
    assert msg.linear_acceleration_covariance[0] == 0.0  # left as it was
    assert imu_sample_from_msg(msg, fallback_stamp_s=0.0) == pytest.approx(
        ImuSample(3.0, 0.25, 0.4)
    )
    # No orientation: flagged as the message definition asks, and the sample has no yaw.
    fill_imu(
        msg,
        stamp=seconds_to_stamp(0.0),
        orientation_xyzw=None,
        gyro_rad_s=[0, 0, 1],
        accel_m_s2=[0, 0, 0],
    )
    assert msg.orientation_covariance[0] == -1.0
    assert imu_sample_from_msg(msg, fallback_stamp_s=7.0) == ImuSample(7.0, 1.0, None)
