"""``trajectory_tracker``: odometry in, ``cmd_vel`` out; a thin adapter over :mod:`.tracker`.

Also publishes ``trajectory/reference`` (desired pose and twist, stamped like the pose it judges),
``trajectory/path`` (transient local) and ``trajectory/status`` (JSON; on change and at 2 Hz).
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import String

from mecanum_description import interfaces as api
from mecanum_kinematics import ros_convert as rc
from mecanum_kinematics.odometry import Pose2D
from mecanum_kinematics.ros_main import spin_node, spin_until_done
from mecanum_kinematics.ros_params import declare_node_params
from mecanum_trajectory.odometry_watch import LogLines, OdometryWatch, StartGate
from mecanum_trajectory.tracker import TrackerCore, TrackerParams, TrackerState, TrackerStep

WAITING_FOR_CONSUMER = "odometry arrives; no /cmd_vel consumer (not a recorder) heard us yet"


class TrajectoryTrackerNode(Node):
    """Follows one trajectory, then reports done (``done_future`` completes)."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("trajectory_tracker", **node_kwargs)
        self.params = p = declare_node_params(self, TrackerParams)
        self.core = TrackerCore(p, now_s=self._now_s())  # the logic: state, status
        self._watch = OdometryWatch(p.odom_topic, p.odom_timeout_s, now_s=time.monotonic())
        self.done_future = Future()
        cmd_type = TwistStamped if p.use_stamped_cmd_vel else Twist
        self._cmd_pub = rc.contract_publisher(self, cmd_type, api.CMD_VEL)
        self._ref_pub = rc.contract_publisher(self, Odometry, api.TRAJECTORY_REFERENCE)
        self._ref_msg = Odometry()  # refilled for each publish: building one costs more
        self._path_pub = rc.contract_publisher(self, Path, api.TRAJECTORY_PATH)
        self._status_pub = rc.contract_publisher(self, String, api.TRAJECTORY_STATUS)
        qos = rc.qos_profile(api.ODOM.qos)
        self.create_subscription(Odometry, p.odom_topic, self._on_message, qos, raw=True)
        self.create_timer(1.0 / p.control_rate_hz, self._on_timer)  # lockstep: stall watch only
        self.create_timer(0.5, self._publish_status)
        lockstep = p.command_on_odometry  # each command answers a state: no probe
        probe = None if lockstep else cmd_type()
        handshake = rc.CommandHandshake(self, self._cmd_pub, probe)
        self._gate: StartGate[rc.PlanarSample] = StartGate(handshake.check, keep_all=lockstep)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._gate_timer = self.create_timer(0.02, self._poll_gate, clock=steady)
        self.create_timer(0.5, self._report_silence, clock=steady)
        self._publish_path()
        self._publish_status()
        self.get_logger().info(self.core.waiting_message())

    @property
    def done(self) -> bool:
        """True once the run is done or aborted and the final zero command was sent."""
        return self.done_future.done()

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_message(self, raw: bytes) -> None:
        sample = rc.odometry_planar_sample(raw)  # stamp and pose only: no message conversion
        self._watch.on_message(sample.stamp_s, now_s=time.monotonic()).emit(self.get_logger())
        for taken in self._gate.offer(sample):  # not before the robot hears us: it would lag
            self._on_odometry(taken)
        if not self._gate.open:
            self.get_logger().info(WAITING_FOR_CONSUMER, throttle_duration_sec=2.0)

    def _poll_gate(self) -> None:
        for held in self._gate.poll():
            self._on_odometry(held)
        if self._gate.open:
            self._gate_timer.cancel()

    def _on_odometry(self, sample: rc.PlanarSample) -> None:
        stamp, pose = sample.stamp_s, Pose2D(sample.x_m, sample.y_m, sample.yaw_rad)
        if not all(math.isfinite(v) for v in pose):
            self.get_logger().warning("ignored a non-finite pose", throttle_duration_sec=1.0)
            return
        first = not self.core.has_odometry
        warnings = self.core.on_odometry(pose, stamp_s=stamp, now_s=self._now_s())
        LogLines(warnings=warnings).emit(self.get_logger())
        if first:
            self.get_logger().info(f"first odometry at {stamp:.3f} s")
            if self.params.relative_to_start_pose:
                self._publish_path()
        if self.params.command_on_odometry:
            self._handle(self.core.step(stamp, fresh_odometry=True))

    def _report_silence(self) -> None:
        expecting = self.core.has_odometry and not self.core.finished
        self._watch.check(now_s=time.monotonic(), expecting=expecting).emit(self.get_logger())

    def _on_timer(self) -> None:
        now = self._now_s()
        step = self.core.watchdog(now) if self.params.command_on_odometry else self.core.step(now)
        if step is not None:
            self._handle(step)

    def _handle(self, step: TrackerStep) -> None:
        LogLines(step.messages, step.warnings).emit(self.get_logger())
        if step.twist is not None:
            stamp, stamped = rc.seconds_to_stamp(step.stamp_s), self.params.use_stamped_cmd_vel
            self._cmd_pub.publish(rc.twist_message(step.twist, stamp=stamp, stamped=stamped))
        if step.reference is not None and step.reference_stamp_s is not None:
            self._ref_pub.publish(rc.fill_odometry(
                self._ref_msg, stamp=rc.seconds_to_stamp(step.reference_stamp_s),
                frame_id=self.params.frame, child_frame_id=self.params.reference_child_frame,
                pose_xyyaw=step.reference.pose, twist_body=step.reference.body_twist,
            ))  # fmt: skip
        if step.status_changed:
            self._publish_status()
        if self.core.finished and not self.done_future.done():
            self.done_future.set_result(self.core.state.value)

    def _publish_status(self) -> None:
        self._status_pub.publish(String(data=self.core.status_json()))

    def _publish_path(self) -> None:
        poses, stamp = self.core.path(self.params.path_step_s).pose, self.get_clock().now().to_msg()
        self._path_pub.publish(rc.path_message(poses, stamp=stamp, frame_id=self.params.frame))


def _run_until_done(node: TrajectoryTrackerNode) -> int:
    exits = node.params.exit_when_done  # else until shut down
    spin_until_done(node, node.done_future if exits else Future(), settle_spins=4)
    return 2 if exits and node.core.state is TrackerState.ABORTED else 0


def main(args: list[str] | None = None) -> int:
    """Console script ``trajectory_tracker``: exit 0 done or stopped, 1 bad config, 2 aborted."""
    return spin_node(
        TrajectoryTrackerNode, args or sys.argv, run=_run_until_done, usage=TrackerParams.specs()
    )


if __name__ == "__main__":
    sys.exit(main())
