"""``trajectory_tracker``: follow a trajectory; odometry in, /cmd_vel out.

A thin adapter over :mod:`mecanum_trajectory.tracker`. Publishes ``/cmd_vel``,
``/trajectory/reference`` (nav_msgs/Odometry: desired pose in ``frame_id``, desired twist in the
desired body frame, stamped like the command it goes with), ``/trajectory/path`` (transient
local) and ``/trajectory/status`` (std_msgs/String, a JSON object; on change and at 2 Hz).
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

import rclpy
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import String

from mecanum_description.interfaces import (
    CMD_VEL,
    ODOM,
    TRAJECTORY_PATH,
    TRAJECTORY_REFERENCE,
    TRAJECTORY_STATUS,
)
from mecanum_kinematics.odometry import Pose2D
from mecanum_kinematics.ros_convert import (
    fill_odometry,
    qos_profile,
    seconds_to_stamp,
    stamp_to_seconds,
    yaw_from_quaternion,
)
from mecanum_kinematics.ros_main import spin_node
from mecanum_kinematics.ros_params import declare_parameters
from mecanum_trajectory.tracker import (
    TRACKER_PARAMS,
    TrackerCore,
    TrackerState,
    TrackerStep,
    isfinite_pose,
    settings_from_params,
)


class TrajectoryTrackerNode(Node):
    """Follows one trajectory, then reports done (``done_future`` completes)."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("trajectory_tracker", **node_kwargs)
        p = declare_parameters(self, TRACKER_PARAMS)
        self._core = TrackerCore(settings_from_params(p), now_s=self._now_s())
        self._frame = str(p["frame_id"])
        self._child = str(p["reference_child_frame_id"])
        self._path_step = float(p["path_step"])  # type: ignore[arg-type]
        self._stamped = bool(p["use_stamped_cmd_vel"])
        self._on_odometry_mode = bool(p["command_on_odometry"])
        self.exit_when_done = bool(p["exit_when_done"])
        self.done_future = Future()
        self._cmd_pub = self.create_publisher(
            TwistStamped if self._stamped else Twist, CMD_VEL.name, qos_profile(CMD_VEL.qos)
        )
        self._ref_pub = self.create_publisher(
            Odometry, TRAJECTORY_REFERENCE.name, qos_profile(TRAJECTORY_REFERENCE.qos)
        )
        self._path_pub = self.create_publisher(
            Path, TRAJECTORY_PATH.name, qos_profile(TRAJECTORY_PATH.qos)
        )
        self._status_pub = self.create_publisher(
            String, TRAJECTORY_STATUS.name, qos_profile(TRAJECTORY_STATUS.qos)
        )
        odom_topic = str(p["odom_topic"])
        self.create_subscription(Odometry, odom_topic, self._on_odometry, qos_profile(ODOM.qos))
        # In lockstep mode the timer only watches for an odometry stall.
        self.create_timer(1.0 / float(p["control_rate"]), self._on_timer)  # type: ignore[arg-type]
        self.create_timer(0.5, self._publish_status)
        # On sim time the clock stops with the odometry (a dead link, a killed simulator), and
        # the watchdog with it: this wall-clock check only says what the tracker waits for.
        self._odom_topic = odom_topic
        self._odom_wall_s = time.monotonic()
        self._last_stamp_s = -math.inf
        self._silent = False
        self.create_timer(0.5, self._report_silence, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._publish_path()
        self._publish_status()
        self.get_logger().info(
            f"waiting for odometry on {odom_topic} (up to "
            f"{self._core.settings.first_odom_timeout_s:g} s) to start "
            f"'{self._core.trajectory.name}' ({self._core.trajectory.duration_s:.2f} s)"
        )

    @property
    def core(self) -> TrackerCore:
        """The tracking logic (state, status)."""
        return self._core

    @property
    def done(self) -> bool:
        """True once the run is done or aborted and the final zero command was sent."""
        return self.done_future.done()

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_odometry(self, msg: Odometry) -> None:
        q = msg.pose.pose.orientation
        p = msg.pose.pose.position
        pose = Pose2D(p.x, p.y, yaw_from_quaternion(q.x, q.y, q.z, q.w))
        if not isfinite_pose(pose):
            self.get_logger().warning(
                "ignored odometry with a non-finite pose", throttle_duration_sec=1.0
            )
            return
        stamp = stamp_to_seconds(msg.header.stamp)
        if self._silent:
            gap = time.monotonic() - self._odom_wall_s
            self.get_logger().info(f"odometry on {self._odom_topic} again after {gap:.1f} s")
            self._silent = False
        if stamp < self._last_stamp_s:
            self.get_logger().warning(
                f"odometry stamps went back from {self._last_stamp_s:.3f} s to {stamp:.3f} s: "
                "its source restarted"
            )
        self._last_stamp_s = stamp
        self._odom_wall_s = time.monotonic()
        first = not self._core.has_odometry
        if first and self._cmd_pub.get_subscription_count() == 0:
            # On two hosts the odometry may be discovered before /cmd_vel is: starting now
            # would run the reference ahead of a robot that gets no command.
            self.get_logger().info(
                "odometry arrives but nothing subscribes to /cmd_vel yet: waiting",
                throttle_duration_sec=2.0,
            )
            return
        for line in self._core.on_odometry(pose, stamp_s=stamp, now_s=self._now_s()):
            self.get_logger().warning(line)
        if first:
            self.get_logger().info(f"first odometry at {stamp:.3f} s")
            if self._core.settings.relative_to_start:
                self._publish_path()
        if self._on_odometry_mode:
            self._handle(self._core.step(stamp, fresh_odometry=True))

    def _report_silence(self) -> None:
        age = time.monotonic() - self._odom_wall_s
        waiting = self._core.has_odometry and not self._core.finished
        if waiting and age > self._core.settings.odom_timeout_s:
            if not self._silent:
                self.get_logger().warning(
                    f"no odometry on {self._odom_topic} for {age:.1f} s: waiting for it"
                )
            self._silent = True

    def _on_timer(self) -> None:
        now = self._now_s()
        step = self._core.watchdog(now) if self._on_odometry_mode else self._core.step(now)
        if step is not None:
            self._handle(step)

    def _handle(self, step: TrackerStep) -> None:
        for line in step.messages:
            self.get_logger().info(line)
        for line in step.warnings:
            self.get_logger().warning(line)
        stamp = seconds_to_stamp(step.stamp_s)
        if step.twist is not None:
            twist = Twist()
            twist.linear.x, twist.linear.y, twist.angular.z = (float(v) for v in step.twist)
            stamped = TwistStamped(twist=twist)
            stamped.header.stamp, stamped.header.frame_id = stamp, "base_link"
            self._cmd_pub.publish(stamped if self._stamped else twist)
        if step.reference is not None:
            ref = step.reference
            self._ref_pub.publish(
                fill_odometry(
                    Odometry(), stamp=stamp, frame_id=self._frame, child_frame_id=self._child,
                    pose_xyyaw=ref.pose, twist_body=ref.body_twist,
                )
            )  # fmt: skip
        if step.status_changed:
            self._publish_status()
        if self._core.finished and not self.done_future.done():
            self.done_future.set_result(self._core.state.value)

    def _publish_status(self) -> None:
        self._status_pub.publish(String(data=self._core.status_json()))

    def _publish_path(self) -> None:
        path = Path()
        path.header.frame_id = self._frame
        path.header.stamp = self.get_clock().now().to_msg()
        sample = self._core.path(self._path_step)
        for x, y, yaw in sample.pose:
            pose = PoseStamped()
            pose.header = path.header
            pose.pose.position.x, pose.pose.position.y = float(x), float(y)
            pose.pose.orientation.z, pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            path.poses.append(pose)
        self._path_pub.publish(path)


def _run_until_done(node: TrajectoryTrackerNode) -> int:
    if not node.exit_when_done:
        rclpy.spin(node)
        return 0
    rclpy.spin_until_future_complete(node, node.done_future)
    for _ in range(4):  # let the final zero command and status go out
        rclpy.spin_once(node, timeout_sec=0.05)
    return 2 if node.core.state is TrackerState.ABORTED else 0


def main(args: list[str] | None = None) -> int:
    """Console script ``trajectory_tracker``: exit 0 done or stopped, 1 bad config, 2 aborted."""
    return spin_node(
        TrajectoryTrackerNode, args if args is not None else sys.argv, run=_run_until_done
    )


if __name__ == "__main__":
    sys.exit(main())
