"""Conversions between this suite's core types and ROS messages (used by the node adapters)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from numpy.typing import NDArray
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from mecanum_description.interfaces import Durability, QosSpec, Reliability


def stamp_to_seconds(stamp: Time) -> float:
    """ROS time stamp -> seconds."""
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def seconds_to_stamp(seconds: float) -> Time:
    """Seconds -> ROS time stamp (rounded to the nanosecond)."""
    total_ns = round(seconds * 1e9)
    return Time(sec=total_ns // 1_000_000_000, nanosec=total_ns % 1_000_000_000)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Heading (rotation about z) of a quaternion, rad."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def planar_covariance_6x6(cov3: NDArray[np.float64], *, fixed_var: float = 1e-9) -> list[float]:
    """Embed an ``(x, y, yaw)`` covariance into ROS's row-major 6x6 ``(x, y, z, roll, pitch, yaw)``.

    z, roll and pitch of a ground robot are fixed, so they get a tiny variance, not "unknown".
    """
    full = np.diag([0.0, 0.0, fixed_var, fixed_var, fixed_var, 0.0])
    index = [0, 1, 5]
    for i, fi in enumerate(index):
        for j, fj in enumerate(index):
            full[fi, fj] = cov3[i, j]
    return [float(v) for v in full.reshape(36)]


def fill_odometry(
    msg: Odometry,
    *,
    stamp: Time,
    frame_id: str,
    child_frame_id: str,
    pose_xyyaw: Sequence[float] | NDArray[np.float64],
    twist_body: Sequence[float] | NDArray[np.float64],
    pose_covariance: NDArray[np.float64] | None = None,
    twist_covariance: NDArray[np.float64] | None = None,
) -> Odometry:
    """Fill a planar ``nav_msgs/Odometry``: pose in ``frame_id``, twist in ``child_frame_id``."""
    x, y, yaw = (float(v) for v in pose_xyyaw)
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x = x
    msg.pose.pose.position.y = y
    msg.pose.pose.position.z = 0.0
    msg.pose.pose.orientation.x = 0.0
    msg.pose.pose.orientation.y = 0.0
    msg.pose.pose.orientation.z = math.sin(yaw / 2.0)
    msg.pose.pose.orientation.w = math.cos(yaw / 2.0)
    vx, vy, wz = (float(v) for v in twist_body)
    msg.twist.twist.linear.x = vx
    msg.twist.twist.linear.y = vy
    msg.twist.twist.angular.z = wz
    if pose_covariance is not None:
        msg.pose.covariance = planar_covariance_6x6(pose_covariance)
    if twist_covariance is not None:
        msg.twist.covariance = planar_covariance_6x6(twist_covariance)
    return msg


def qos_profile(spec: QosSpec) -> QoSProfile:
    """The rclpy profile of a contract QoS (:mod:`mecanum_description.interfaces`)."""
    return QoSProfile(
        depth=spec.depth,
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE
        if spec.reliability is Reliability.RELIABLE
        else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if spec.durability is Durability.TRANSIENT_LOCAL
        else DurabilityPolicy.VOLATILE,
    )
