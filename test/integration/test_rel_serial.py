"""The serial port vanishing and returning, again and again, under a running drive chain.

test_hil_drive.py checks one unplug/replug and the firmware's own command time-out once; this
test repeats the unplug/replug (each time a new virtual_opencr behind the same path, as a
re-enumerated USB device) and measures how soon the wheels turn again, for the figures of
docs/reliability.md.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")

from geometry_msgs.msg import Twist
from helpers.netns import report
from helpers.ros import ros_harness
from helpers.virtual_opencr import VirtualOpenCR, symlink_to
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from mecanum_description.interfaces import JOINT_STATES
from mecanum_hw.hw_node import MecanumHwNode
from mecanum_kinematics import MecanumGeometry
from mecanum_kinematics.drive_node import MecanumDriveNode
from mecanum_kinematics.ros_convert import qos_profile

GEOMETRY = MecanumGeometry(0.04, 0.10, 0.12)  # the defaults of mecanum_drive and virtual_opencr
TWIST = (0.10, 0.05, 0.30)
TOLERANCE_RAD_S = 0.05  # the servo's 0.229 rpm velocity unit is 0.024 rad/s
CYCLES = 3
RECONNECT_PERIOD_S = 0.2


def _overrides(**values: Any) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]  # type: ignore[no-untyped-call]


def test_the_port_vanishes_and_returns_again_and_again(tmp_path: Path) -> None:
    link = tmp_path / "ttyOPENCR"
    boards = [VirtualOpenCR()]
    symlink_to(link, boards[0].path)
    resume_s: list[float] = []
    try:
        with ros_harness() as h:
            h.add(
                MecanumDriveNode(
                    context=h.context,
                    parameter_overrides=_overrides(cmd_timeout=0.5, command_rate=50.0),
                )
            )
            hw = h.add(
                MecanumHwNode(
                    context=h.context,
                    parameter_overrides=_overrides(
                        port=str(link), cmd_timeout=0.5, reconnect_period=RECONNECT_PERIOD_S
                    ),
                )
            )
            probe = h.node("probe")
            joints: list[tuple[float, JointState]] = []
            probe.create_subscription(
                JointState,
                JOINT_STATES.absolute,
                lambda m: joints.append((time.monotonic(), m)),
                qos_profile(JOINT_STATES.qos),  # the contract's: best effort
            )
            cmd = probe.create_publisher(Twist, "/cmd_vel", 10)
            twist = Twist()
            twist.linear.x, twist.linear.y, twist.angular.z = TWIST
            expected = GEOMETRY.wheel_speeds_from_twist(TWIST)

            def turning_since(start: float, timeout_s: float) -> float | None:
                """Seconds from ``start`` to fresh states showing the commanded wheel speeds."""
                while time.monotonic() < start + timeout_s:
                    cmd.publish(twist)
                    h.spin_for(0.02)
                    fresh = bool(joints) and joints[-1][0] > start
                    speeds = joints[-1][1].velocity if joints else []
                    if fresh and np.allclose(speeds, expected, atol=TOLERANCE_RAD_S):
                        return joints[-1][0] - start
                return None

            assert h.spin_until(lambda: cmd.get_subscription_count() > 0 and bool(joints))
            first = turning_since(time.monotonic(), 10.0)
            assert first is not None, hw._driver.last_problem
            for cycle in range(CYCLES):
                boards[-1].stop()  # unplugged
                for _ in range(25):
                    cmd.publish(twist)
                    h.spin_for(0.02)
                count = len(joints)
                h.spin_for(0.3)
                assert len(joints) == count, f"cycle {cycle}: states with the board unplugged"
                assert not hw._driver.connected
                boards.append(VirtualOpenCR())  # plugged in again, a new pty behind the link
                symlink_to(link, boards[-1].path)
                took = turning_since(time.monotonic(), 5.0)
                assert took is not None, f"cycle {cycle}: {hw._driver.last_problem}"
                resume_s.append(took)
            assert hw._driver.counters.connects == CYCLES + 1
    finally:
        for board in boards:
            board.stop()
    report(
        "serial port unplugged and replugged, wheels turning again after",
        f"{max(resume_s):.2f} s at worst over {CYCLES} cycles "
        f"(reconnect_period {RECONNECT_PERIOD_S} s; {CYCLES}/{CYCLES} resumed)",
    )
    # One reconnect period to find the new port, then the servos' acceleration.
    assert max(resume_s) < RECONNECT_PERIOD_S + 1.5
