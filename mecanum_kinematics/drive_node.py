"""``mecanum_drive``: cmd_vel -> wheel_commands, and joint_states (+ imu) -> odom (+ TF).

Wiring only: the drive logic is :class:`~mecanum_kinematics.drive.DriveCore`; the odometry is
whatever :func:`~mecanum_kinematics.drive.build_odometry` makes of the parameters, behind one
interface (:class:`~mecanum_kinematics.estimator.OdometryEstimator`).
"""

from __future__ import annotations

import sys
import time
from typing import Any

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

from mecanum_description.interfaces import CMD_VEL, IMU, JOINT_STATES, ODOM, RESET_ODOMETRY
from mecanum_description.interfaces import WHEEL_COMMANDS as WHEELS
from mecanum_kinematics import ros_convert as rc
from mecanum_kinematics.drive import CommandVerdict, DriveConfig, DriveCore, build_odometry
from mecanum_kinematics.estimator import OdometrySample
from mecanum_kinematics.ros_main import spin_node
from mecanum_kinematics.ros_params import declare_node_params


class MecanumDriveNode(Node):
    """Wheel commands from twists, odometry from joint states (and the IMU)."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("mecanum_drive", **node_kwargs)
        c = self._config = declare_node_params(self, DriveConfig)
        self._core = DriveCore(c)
        self._odometry = build_odometry(c)
        self._joint_names = list(c.joint_names)
        self._wheel_pub = rc.contract_publisher(self, JointState, WHEELS)
        self._odom_pub = rc.contract_publisher(self, Odometry, ODOM)
        # Filled again for each publication (publish copies): building them costs more.
        self._wheels_msg, self._odom_msg = JointState(name=self._joint_names), Odometry()
        cmd_type = TwistStamped if c.use_stamped_cmd_vel else Twist
        # /cmd_vel only once the wheels' consumer hears us (see subscribe_once_heard).
        rc.subscribe_once_heard(
            self,
            rc.CommandHandshake(self, self._wheel_pub, self._wheels_message(self._now_s())),
            lambda: rc.contract_subscription(self, cmd_type, CMD_VEL, self._on_cmd_vel),
            waiting=f"not taking {CMD_VEL.name} yet: no consumer of {WHEELS.name} heard us",
        )
        rc.contract_subscription(self, JointState, JOINT_STATES, self._on_joint_states, raw=True)
        self.create_service(Trigger, RESET_ODOMETRY.name, self._on_reset)
        imu_timeout = self._odometry.imu_timeout_s
        if imu_timeout is not None:
            self.create_subscription(Imu, c.imu_topic, self._on_imu, rc.qos_profile(IMU.qos))
            # Wall clock: simulated time stands still while a lockstep simulation waits.
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(min(0.05, imu_timeout / 2.0), self._poll_imu, clock=steady)
        # Repeats the command when none came for 1/command_rate (reset at each new one).
        rate = c.command_rate_hz
        self._repeat = self.create_timer(1.0 / rate, self._publish_wheels) if rate > 0 else None
        self._tf = rc.tf_broadcaster(self) if c.publish_tf else None

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_cmd_vel(self, msg: Twist | TwistStamped) -> None:
        twist = msg.twist if isinstance(msg, TwistStamped) else msg
        stamp = rc.stamp_to_seconds(msg.header.stamp) if isinstance(msg, TwistStamped) else None
        values = (twist.linear.x, twist.linear.y, twist.angular.z)
        now = self._now_s()
        verdict = self._core.on_twist(values, now_s=now, stamp_s=stamp or None)
        if verdict is not CommandVerdict.ACCEPTED:
            self.get_logger().warning(
                f"refused /cmd_vel {values}: {verdict.value} ({self._core.rejected_count} so far)",
                throttle_duration_sec=1.0,
            )
            return
        self._publish_wheels(now)
        if self._repeat is not None:
            self._repeat.reset()

    def _wheels_message(self, now_s: float, msg: JointState | None = None) -> JointState:
        command = self._core.command(now_s)
        msg = JointState(name=self._joint_names) if msg is None else msg
        msg.header.stamp = rc.seconds_to_stamp(command.stamp_s)
        msg.velocity = command.wheel_speeds_rad_s.tolist()
        return msg

    def _publish_wheels(self, now_s: float | None = None) -> None:
        now = self._now_s() if now_s is None else now_s
        self._wheel_pub.publish(self._wheels_message(now, self._wheels_msg))

    def _on_joint_states(self, raw: bytes) -> None:
        msg = rc.joint_state_fields(raw)  # read in place: no message conversion
        try:
            positions = [msg.positions[msg.names.index(n)] for n in self._joint_names]
        except (ValueError, IndexError):
            self.get_logger().warning(
                f"{JOINT_STATES.name} lacks positions for {self._joint_names}",
                throttle_duration_sec=5.0,
            )
            return
        stamp = msg.stamp_s or self._now_s()
        self._publish(self._odometry.on_wheels(positions, stamp, now_s=time.monotonic()))

    def _on_imu(self, msg: Imu) -> None:
        sample = rc.imu_sample_from_msg(msg, fallback_stamp_s=self._now_s())
        self._publish(self._odometry.on_imu(sample, now_s=time.monotonic()))

    def _poll_imu(self) -> None:
        self._publish(self._odometry.poll(time.monotonic()))

    def _publish(self, samples: list[OdometrySample]) -> None:
        for warning in self._odometry.take_warnings():
            self.get_logger().warning(warning, throttle_duration_sec=5.0)
        c = self._config
        for sample in samples:
            if sample.result.skipped:
                self.get_logger().warning(
                    f"odometry sample skipped: {sample.result.value}", throttle_duration_sec=1.0
                )
            odom = rc.odometry_from_sample(
                sample, frame_id=c.odom_frame, child_frame_id=c.base_frame, msg=self._odom_msg
            )
            self._odom_pub.publish(odom)
            if self._tf is not None:
                self._tf.sendTransform(rc.transform_from_odometry(odom))

    def _on_reset(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        pose = self._config.initial_pose
        self._odometry.reset(pose)
        response.success = True
        response.message = f"odometry reset to ({pose.x:g}, {pose.y:g}, {pose.yaw:g})"
        return response


def main(args: list[str] | None = None) -> int:
    """Console script ``mecanum_drive``."""
    return spin_node(MecanumDriveNode, args or sys.argv, usage=DriveConfig.specs())


if __name__ == "__main__":
    sys.exit(main())
