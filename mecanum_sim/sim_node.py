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

from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from mecanum_description.interfaces import (
    RESET_SIMULATION,
    WHEEL_COMMANDS,
)
from mecanum_kinematics.ros_convert import (
    contract_subscription,
    stamp_to_seconds,
)
from mecanum_kinematics.ros_main import spin_node
from mecanum_kinematics.ros_params import declare_node_params
from mecanum_sim.errors import SimError
from mecanum_sim.lockstep import LockstepAction, LockstepWatch
from mecanum_sim.render import FrameRecorder
from mecanum_sim.ros_state import SimStatePublisher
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
        self._state_out = SimStatePublisher(self, c)
        quiet = SubscriptionEventCallbacks(use_default_callbacks=False)
        contract_subscription(
            self, JointState, WHEEL_COMMANDS, self._on_command, event_callbacks=quiet
        )
        self.create_service(Trigger, RESET_SIMULATION.name, self._on_reset)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._watch = LockstepWatch(c.lockstep_timeout_s, created_s=time.monotonic())
        self._timed_out = False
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
        if released and self._config.lockstep and self._watch.published_s is not None:
            self._step_and_publish()

    def _check_lockstep(self) -> None:
        ready = self._state_out.joint_pub.get_subscription_count() > 0
        action = self._watch.check(
            time.monotonic(), graph_ready=ready and self.count_publishers(WHEEL_COMMANDS.name) > 0
        )
        if action in (LockstepAction.REPUBLISH, LockstepAction.STEP_ON):
            self.get_logger().warning(
                f"lockstep: no {WHEEL_COMMANDS.name} stamped {self._stepper.time_s:.3f} s "
                f"within {self._watch.timeout_s:g} s; {action.value}",
                throttle_duration_sec=5.0,
            )
        if action is LockstepAction.STEP_ON:
            self._step_and_publish()
        elif action is not LockstepAction.WAIT:
            self._publish(stepped=False)

    def _step_and_publish(self) -> None:
        self._stepper.advance()
        self._publish()
        timed_out = self._stepper.command_timed_out
        if timed_out != self._timed_out:
            self._timed_out = timed_out
            if timed_out:
                self.get_logger().warning(
                    f"no {WHEEL_COMMANDS.name} for {self._stepper.cmd_timeout_s:g} s: "
                    "wheels stopped, waiting for commands"
                )
            else:
                self.get_logger().info(f"{WHEEL_COMMANDS.name} again: driving")

    def _publish(self, *, stepped: bool = True) -> None:
        self._state_out.publish(self._stepper.state())
        self._watch.published(time.monotonic(), stepped=stepped)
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
