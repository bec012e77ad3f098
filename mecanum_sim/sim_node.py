"""``mecanum_sim``: wheel_commands -> MuJoCo -> joint_states, ground_truth/odom, imu, /clock.

A thin adapter over :class:`mecanum_sim.stepper.SimStepper`. Every state message for time t_k is
stamped t_k (sim time); the node owns /clock and runs on sim time itself. Paced mode steps in a
wall-clock timer; lockstep mode steps as soon as the command stamped t_k arrives (from the
subscription callback itself, so nothing waits on wall time). Without that command within
``lockstep_timeout`` it publishes the same state once more (the state topics are best effort: it
or the odometry made from it may have been lost), and after a second ``lockstep_timeout`` steps
on with the last command.
"""

from __future__ import annotations

import sys
import time
from typing import Any

from nav_msgs.msg import Odometry
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

from mecanum_description.interfaces import (
    CLOCK,
    GROUND_TRUTH_ODOM,
    IMU,
    JOINT_STATES,
    RESET_SIMULATION,
    WHEEL_COMMANDS,
)
from mecanum_kinematics.noise import ImuNoise
from mecanum_kinematics.ros_convert import (
    fill_imu,
    fill_odometry,
    qos_profile,
    seconds_to_stamp,
    stamp_to_seconds,
)
from mecanum_kinematics.ros_main import spin_node
from mecanum_kinematics.ros_params import declare_node_params
from mecanum_sim.errors import SimError
from mecanum_sim.render import FrameRecorder
from mecanum_sim.stepper import SimNodeConfig, build_stepper


class MecanumSimNode(Node):
    """The simulated robot behind the same topics as the real one."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("mecanum_sim", **node_kwargs)
        # The simulator is the clock: it stamps everything with its own step time and paces
        # itself on the wall clock, so it does not listen to its own /clock (which would cost a
        # message and a callback per step).
        c = declare_node_params(self, SimNodeConfig)
        self._config = c
        self._stepper = build_stepper(c)
        sim = self._stepper.sim
        self._recorder: FrameRecorder | None = None
        if c.render_file:
            width, height = c.render_size
            self._recorder = FrameRecorder(
                sim, c.render_file, fps=c.render_fps, width=width, height=height
            )
        # No QoS-event handlers: each is one more waitable the executor polls on every spin,
        # which costs more than the physics at lockstep speed.
        events = PublisherEventCallbacks(use_default_callbacks=False)
        self._joint_pub = self.create_publisher(
            JointState, JOINT_STATES.name, qos_profile(JOINT_STATES.qos), event_callbacks=events
        )
        self._odom_pub = self.create_publisher(
            Odometry,
            GROUND_TRUTH_ODOM.name,
            qos_profile(GROUND_TRUTH_ODOM.qos),
            event_callbacks=events,
        )
        self._imu_pub = self.create_publisher(
            Imu, IMU.name, qos_profile(IMU.qos), event_callbacks=events
        )
        self._clock_pub = self.create_publisher(
            ClockMsg, CLOCK.name, qos_profile(CLOCK.qos), event_callbacks=events
        )
        self._joint_msg = JointState(name=list(c.joint_names))
        self._odom_msg = Odometry()
        self._imu_msg = Imu(
            angular_velocity_covariance=ImuNoise().rate_covariance_3x3(c.publish_rate_hz)
        )
        self._imu_msg.header.frame_id = c.frame(c.imu_frame_id)
        self._clock_msg = ClockMsg()
        self.create_subscription(
            JointState,
            WHEEL_COMMANDS.name,
            self._on_command,
            qos_profile(WHEEL_COMMANDS.qos),
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
        )
        self.create_service(Trigger, RESET_SIMULATION.name, self._on_reset)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._published_wall: float | None = None
        self._timed_out = False
        self._republished = False  # the current state was published a second time (lockstep)
        self._created_wall = time.monotonic()
        if c.lockstep:
            self.create_timer(
                min(0.02, c.lockstep_timeout_s / 4.0), self._check_lockstep, clock=wall
            )
        else:
            self.create_timer(c.period_s / c.real_time_factor, self._step_and_publish, clock=wall)
            self._publish()
        mode = "lockstep" if c.lockstep else f"paced x{c.real_time_factor:g}"
        self.get_logger().info(
            f"{sim.roller_count} rollers/wheel, step {sim.timestep_s * 1e3:g} ms, "
            f"{1.0 / c.period_s:g} Hz, {mode}, geometry {sim.geometry}"
        )

    def _on_command(self, msg: JointState) -> None:
        released = self._stepper.on_command(
            msg.name, msg.velocity, stamp_to_seconds(msg.header.stamp)
        )
        if released and self._config.lockstep and self._published_wall is not None:
            self._step_and_publish()

    def _check_lockstep(self) -> None:
        now = time.monotonic()
        timeout = self._config.lockstep_timeout_s
        if self._published_wall is None:
            # First state: wait (bounded) until someone listens and someone commands.
            ready = self._joint_pub.get_subscription_count() > 0
            ready = ready and self.count_publishers(WHEEL_COMMANDS.name) > 0
            if ready or now - self._created_wall > timeout:
                self._publish()
        elif now - self._published_wall > timeout:
            # Once more first: the state topics are best effort, the state may have been lost.
            again = not self._republished
            then = "publishing that state again" if again else "stepping on with the last command"
            self.get_logger().warning(
                f"lockstep: no {WHEEL_COMMANDS.name} stamped {self._stepper.time_s:.3f} s "
                f"within {timeout:g} s; {then}",
                throttle_duration_sec=5.0,
            )
            self._republished = again
            self._publish() if again else self._step_and_publish()

    def _step_and_publish(self) -> None:
        self._stepper.advance()
        self._republished = False
        self._publish()
        timed_out = self._stepper.command_timed_out
        if timed_out != self._timed_out:
            self._timed_out = timed_out
            if timed_out:
                self.get_logger().warning(
                    f"no {WHEEL_COMMANDS.name} for {self._stepper.cmd_timeout_s:g} s: "
                    "wheels stopped, "
                    "waiting for commands"
                )
            else:
                self.get_logger().info(f"{WHEEL_COMMANDS.name} again: driving")

    def _publish(self) -> None:
        s = self._stepper.state()
        stamp = seconds_to_stamp(s.time_s)
        self._clock_msg.clock = stamp
        self._clock_pub.publish(self._clock_msg)
        j = self._joint_msg
        j.header.stamp = stamp
        j.position = s.wheel_positions.tolist()
        j.velocity = s.wheel_velocities.tolist()
        self._joint_pub.publish(j)
        odom = fill_odometry(
            self._odom_msg,
            stamp=stamp,
            frame_id=self._config.frame(self._config.odom_frame_id),
            child_frame_id=self._config.frame(self._config.base_frame_id),
            pose_xyyaw=s.pose,
            twist_body=s.body_twist,
        )
        self._odom_pub.publish(odom)
        imu = fill_imu(
            self._imu_msg,
            stamp=stamp,
            orientation_xyzw=s.imu.orientation,
            gyro_rad_s=s.imu.gyro,
            accel_m_s2=s.imu.accel,
        )
        self._imu_pub.publish(imu)
        self._published_wall = time.monotonic()
        if self._recorder is not None:
            self._recorder.capture_due()

    def destroy_node(self) -> None:
        """Write the video, if one is being recorded, then destroy the node."""
        if self._recorder is not None:
            try:
                self.get_logger().info(f"wrote {self._recorder.write()}")
            except SimError as err:
                self.get_logger().error(str(err))
            self._recorder = None
        super().destroy_node()

    def _on_reset(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        pose = self._config.initial_pose
        self._stepper.reset(pose)
        self._publish()
        response.success = True
        response.message = f"robot reset to x={pose.x:g} m, y={pose.y:g} m, yaw={pose.yaw:g} rad"
        return response


def main(args: list[str] | None = None) -> int:
    """Console script ``mecanum_sim``."""
    return spin_node(MecanumSimNode, args or sys.argv, usage=SimNodeConfig.specs())


if __name__ == "__main__":
    sys.exit(main())
