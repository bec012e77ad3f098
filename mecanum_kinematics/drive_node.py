"""``mecanum_drive``: cmd_vel -> wheel_commands, and joint_states (+ imu) -> odom (+ TF).

With ``use_imu_heading`` the heading of /odom comes from the IMU's z gyro: /odom for the joint
state at t_k goes out once the gyro has reached t_k (or after ``imu_timeout`` wall seconds, with
the wheels' heading; see :class:`~mecanum_kinematics.odometry.GyroWheelOdometry`).

A thin adapter: the logic lives in :mod:`mecanum_kinematics.drive` and
:mod:`mecanum_kinematics.odometry`.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np
from geometry_msgs.msg import TransformStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

from mecanum_description.interfaces import (
    CMD_VEL,
    IMU,
    JOINT_STATES,
    ODOM,
    RESET_ODOMETRY,
    WHEEL_COMMANDS,
)
from mecanum_kinematics.drive import (
    DRIVE_PARAMS,
    CommandVerdict,
    DriveCore,
    ImuHeading,
    drive_config_from_params,
)
from mecanum_kinematics.odometry import (
    GyroIntegrator,
    GyroWheelOdometry,
    ImuYawTrack,
    OdometrySample,
    OdometryUpdate,
    WheelOdometry,
)
from mecanum_kinematics.ros_convert import (
    fill_odometry,
    qos_profile,
    seconds_to_stamp,
    stamp_to_seconds,
    yaw_from_quaternion,
)
from mecanum_kinematics.ros_main import spin_node
from mecanum_kinematics.ros_params import declare_parameters

try:  # tf2_ros comes with a full ROS 2 install, not with the PyPI wheels
    from tf2_ros import TransformBroadcaster
except ImportError as _tf_import_error:
    TransformBroadcaster = None
    _TF_MISSING = str(_tf_import_error)


class MecanumDriveNode(Node):
    """Wheel commands from twists, wheel odometry from joint states."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("mecanum_drive", **node_kwargs)
        p = declare_parameters(self, DRIVE_PARAMS)
        self._core = DriveCore(drive_config_from_params(p))
        c = self._core.config
        self._odometry = WheelOdometry(
            c.geometry,
            max_wheel_speed=c.max_wheel_speed_rad_s,
            calibration=c.odometry_calibration,
        )
        self._odometry.reset(c.initial_pose)
        self._fused: GyroWheelOdometry | None = None
        self._orientation = False
        if c.use_imu_heading:
            self._orientation = c.imu_heading is ImuHeading.ORIENTATION
            track = ImuYawTrack() if self._orientation else GyroIntegrator()
            self._fused = GyroWheelOdometry(
                self._odometry, gyro_timeout_s=c.imu_timeout_s, track=track
            )
        self._joint_names = [str(n) for n in p["wheel_joint_names"]]  # type: ignore[union-attr]
        self._odom_frame = str(p["odom_frame_id"])
        self._base_frame = str(p["base_frame_id"])
        self._stamped = bool(p["use_stamped_cmd_vel"])
        self._imu_topic = str(p["imu_topic"])
        self._wheel_pub = self.create_publisher(
            JointState, WHEEL_COMMANDS.name, qos_profile(WHEEL_COMMANDS.qos)
        )
        self._odom_pub = self.create_publisher(Odometry, ODOM.name, qos_profile(ODOM.qos))
        cmd_type = TwistStamped if self._stamped else Twist
        self.create_subscription(cmd_type, CMD_VEL.name, self._on_cmd_vel, qos_profile(CMD_VEL.qos))
        self.create_subscription(
            JointState, JOINT_STATES.name, self._on_joint_states, qos_profile(JOINT_STATES.qos)
        )
        self.create_service(Trigger, RESET_ODOMETRY.name, self._on_reset)
        if self._fused is not None:
            self.create_subscription(Imu, self._imu_topic, self._on_imu, qos_profile(IMU.qos))
            # Wall clock: simulated time stands still while a lockstep simulation waits.
            period = min(0.05, c.imu_timeout_s / 2.0)
            self.create_timer(period, self._poll_imu, clock=Clock(clock_type=ClockType.STEADY_TIME))
        rate = float(p["command_rate"])  # type: ignore[arg-type]
        if rate > 0.0:
            self.create_timer(1.0 / rate, self._publish_wheels)
        self._tf = None
        if bool(p["publish_tf"]):
            if TransformBroadcaster is None:
                self.get_logger().info(
                    f"TF odom -> base_link is off: tf2_ros missing ({_TF_MISSING})"
                )
            else:
                self._tf = TransformBroadcaster(self)

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_cmd_vel(self, msg: Twist | TwistStamped) -> None:
        twist = msg.twist if isinstance(msg, TwistStamped) else msg
        stamp = stamp_to_seconds(msg.header.stamp) if isinstance(msg, TwistStamped) else None
        values = (twist.linear.x, twist.linear.y, twist.angular.z)
        verdict = self._core.on_twist(values, now_s=self._now_s(), stamp_s=stamp or None)
        if verdict is not CommandVerdict.ACCEPTED:
            self.get_logger().warning(
                f"refused /cmd_vel {values}: {verdict.value} ({self._core.rejected_count} so far)",
                throttle_duration_sec=1.0,
            )
            return
        self._publish_wheels()

    def _publish_wheels(self) -> None:
        command = self._core.command(self._now_s())
        msg = JointState()
        msg.header.stamp = seconds_to_stamp(command.stamp_s)
        msg.name = self._joint_names
        msg.velocity = [float(v) for v in command.wheel_speeds_rad_s]
        self._wheel_pub.publish(msg)

    def _on_joint_states(self, msg: JointState) -> None:
        try:
            index = [msg.name.index(n) for n in self._joint_names]
            positions = np.array([msg.position[i] for i in index])
        except (ValueError, IndexError):
            self.get_logger().warning(
                f"{JOINT_STATES.name} lacks positions for {self._joint_names}",
                throttle_duration_sec=5.0,
            )
            return
        stamp = stamp_to_seconds(msg.header.stamp) or self._now_s()
        if self._fused is not None:
            self._publish_odometry(self._fused.on_wheels(positions, stamp, now_s=time.monotonic()))
            return
        result = self._odometry.update(positions, stamp)
        self._publish_odometry([self._odometry.sample(stamp, result)])

    def _on_imu(self, msg: Imu) -> None:
        assert self._fused is not None
        stamp = stamp_to_seconds(msg.header.stamp) or self._now_s()
        if self._orientation:
            q = msg.orientation
            yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
            self._publish_odometry(self._fused.on_orientation(stamp, yaw))
        else:
            self._publish_odometry(self._fused.on_gyro(stamp, msg.angular_velocity.z))

    def _poll_imu(self) -> None:
        assert self._fused is not None
        lost_before = self._fused.gyro_lost
        samples = self._fused.poll(time.monotonic())
        if samples and not lost_before:
            timeout = self._fused.gyro_timeout_s
            self.get_logger().warning(
                f"no {self._imu_topic} for {timeout:g} s: odometry heading from the wheels for now"
            )
        self._publish_odometry(samples)

    def _publish_odometry(self, samples: list[OdometrySample]) -> None:
        for sample in samples:
            if sample.result not in (OdometryUpdate.UPDATED, OdometryUpdate.INITIALIZED):
                self.get_logger().warning(
                    f"odometry sample skipped: {sample.result.value}", throttle_duration_sec=1.0
                )
            odom = fill_odometry(
                Odometry(),
                stamp=seconds_to_stamp(sample.stamp_s),
                frame_id=self._odom_frame,
                child_frame_id=self._base_frame,
                pose_xyyaw=sample.pose.as_array(),
                twist_body=sample.twist,
                pose_covariance=sample.pose_covariance,
                twist_covariance=sample.twist_covariance,
            )
            self._odom_pub.publish(odom)
            if self._tf is not None:
                t = TransformStamped()
                t.header = odom.header
                t.child_frame_id = self._base_frame
                t.transform.translation.x = odom.pose.pose.position.x
                t.transform.translation.y = odom.pose.pose.position.y
                t.transform.rotation = odom.pose.pose.orientation
                self._tf.sendTransform(t)

    def _on_reset(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        pose = self._core.config.initial_pose
        if self._fused is not None:
            self._fused.reset(pose)
        else:
            self._odometry.reset(pose)
        response.success = True
        response.message = f"odometry reset to ({pose.x:g}, {pose.y:g}, {pose.yaw:g})"
        return response


def main(args: list[str] | None = None) -> int:
    """Console script ``mecanum_drive``."""
    return spin_node(MecanumDriveNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
