"""``mecanum_teleop``: drive the robot from the keyboard (or a joystick) on ``cmd_vel``.

Keys: ``i``/``,`` forward/back, ``j``/``l`` strafe left/right, ``u o m .`` diagonals, ``q``/``e``
turn left/right, ``+``/``-`` faster/slower, space or ``k`` stop; hold a key to keep moving. Also
takes ``sensor_msgs/Joy`` on ``joy`` (left stick: drive and strafe, right stick: turn, hold
button 4 as the dead-man). If the terminal stops answering for ``deadman_timeout`` (closed, hung
up) the robot is stopped and the node exits with status 1. Publishes ``geometry_msgs/Twist`` (or
``TwistStamped`` with ``stamped``) within the limits of the robot YAML. Logic:
:mod:`mecanum_bringup.teleop`.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import sys
import termios
import threading
import time
import tty
from pathlib import Path
from typing import Any

from geometry_msgs.msg import Twist, TwistStamped
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import Joy

from mecanum_bringup import teleop
from mecanum_bringup.run_plan import robot_description, usable_wheel_speed_rad_s
from mecanum_description.interfaces import CMD_VEL, JOY
from mecanum_kinematics.ros_convert import qos_profile
from mecanum_kinematics.ros_main import spin_node, spin_until_done
from mecanum_kinematics.ros_params import declare_parameters


class TeleopNode(Node):
    """Keys from the terminal (a reader thread) and Joy messages to ``cmd_vel``."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("mecanum_teleop", **node_kwargs)
        c = teleop.settings_from_params(declare_parameters(self, teleop.TELEOP_PARAMS))
        robot, geometry = robot_description(Path(c.config_file) if c.config_file else None)
        limits = teleop.limits_for(
            robot.limits.max_linear_speed_m_s, robot.limits.max_angular_speed_rad_s,
            usable_wheel_speed_rad_s(robot), geometry,
            linear_m_s=c.max_linear_speed_m_s, angular_rad_s=c.max_angular_speed_rad_s,
        )  # fmt: skip
        self._keys = teleop.KeyTeleop(
            limits, speed_fraction=c.speed_fraction, key_timeout_s=c.key_timeout_s
        )
        self._limits, self._stamped, self._frame = limits, c.stamped, c.frame_id
        self._mapping = c.joy_mapping
        self._deadman_s, self._joy_timeout_s = c.deadman_timeout_s, c.joy_timeout_s
        cmd_type = TwistStamped if self._stamped else Twist
        self._pub = self.create_publisher(cmd_type, CMD_VEL.name, qos_profile(CMD_VEL.qos))
        self.create_subscription(Joy, JOY.name, self._on_joy, qos_profile(JOY.qos))
        self._lock = threading.Lock()
        self._joy: tuple[tuple[float, float, float], float] | None = None
        self._heard_s = time.monotonic()
        self._last: tuple[float, float, float] = teleop.ZERO
        self._line = ""
        self._hung_up = False  # SIGHUP: the terminal was closed
        self.done = Future()
        self._keyboard = c.keyboard
        if self._keyboard:
            if not os.isatty(sys.stdin.fileno()):
                msg = "mecanum_teleop reads keys from a terminal; -p keyboard:=false for Joy only"
                raise teleop.TeleopError(msg)
            print(teleop.HELP, flush=True)
            signal.signal(signal.SIGHUP, lambda *_: setattr(self, "_hung_up", True))
            threading.Thread(target=self._read_keys, daemon=True).start()
        self.create_timer(1.0 / c.rate_hz, self._tick)

    def _read_keys(self) -> None:
        fd = sys.stdin.fileno()
        saved = termios.tcgetattr(fd)
        tty.setcbreak(fd)
        try:
            while not self.done.done():
                ready, _, _ = select.select([fd], [], [], 0.05)
                data = os.read(fd, 32) if ready else b"?"
                if not data:
                    return  # end of file: the terminal is gone; the dead-man time-out stops
                with self._lock:
                    self._heard_s = time.monotonic()
                    for key in data.decode(errors="replace") if ready else "":
                        self._keys.press(key, self._heard_s)
        except OSError:
            return  # hung up (EIO): as above
        finally:
            with contextlib.suppress(termios.error):
                termios.tcsetattr(fd, termios.TCSADRAIN, saved)

    def _on_joy(self, msg: Joy) -> None:
        try:
            twist = teleop.joy_twist(msg.axes, msg.buttons, self._mapping, self._limits)
        except teleop.TeleopError as err:
            self.get_logger().warning(str(err), throttle_duration_sec=5.0)
            return
        with self._lock:
            self._joy = (twist, time.monotonic())

    def _tick(self) -> None:
        now = time.monotonic()
        with self._lock:
            lost = self._hung_up or (self._keyboard and now - self._heard_s > self._deadman_s)
            if lost:
                self._keys.stop()
            twist, motion = self._keys.twist(now), self._keys.motion(now)
            joy = self._joy if self._joy and now - self._joy[1] <= self._joy_timeout_s else None
            if joy is not None and (joy[0] != teleop.ZERO or twist == teleop.ZERO):
                twist, motion = joy[0], "joystick"
        if twist != teleop.ZERO or self._last != teleop.ZERO:
            self._publish(twist)  # while moving, and one zero when stopping
        self._last = twist
        line = teleop.status_line(motion, twist, self._keys.speed_fraction)
        if line != self._line and self._keyboard:
            print(f"\r{line}", end="", flush=True)
            self._line = line
        if lost and not self.done.done():
            self.get_logger().error("the terminal is gone: robot stopped")
            self.done.set_result(1)

    def _publish(self, twist: tuple[float, float, float]) -> None:
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = twist
        if not self._stamped:
            self._pub.publish(msg)
            return
        stamped = TwistStamped(twist=msg)
        stamped.header.stamp, stamped.header.frame_id = self.get_clock().now().to_msg(), self._frame
        self._pub.publish(stamped)


def _run(node: TeleopNode) -> int:
    spin_until_done(node, node.done)
    return int(node.done.result() or 0)


def main(args: list[str] | None = None) -> int:
    """Console script ``mecanum_teleop``: 0 after Ctrl-C, 1 on a bad setting or lost terminal."""
    return spin_node(TeleopNode, args or sys.argv, run=_run, usage=teleop.TELEOP_PARAMS)


if __name__ == "__main__":
    sys.exit(main())
