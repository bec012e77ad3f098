"""Hardware in the loop: mecanum_drive + mecanum_hw + the firmware's virtual_opencr on a pty.

The nodes run in-process over real DDS; the board is the C++ firmware core with four simulated
XL430s (``firmware/build/virtual_opencr``). Wheel speeds come back through the simulated
encoders, so these tests see what a user would see on the robot.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")

from geometry_msgs.msg import Twist
from helpers.netns import report
from helpers.ros import RosHarness, ros_harness
from helpers.virtual_opencr import VirtualOpenCR, symlink_to
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from mecanum_description.interfaces import CMD_VEL, JOINT_STATES
from mecanum_hw import control_table as ct
from mecanum_hw.hw_node import MecanumHwNode
from mecanum_hw.opencr import OpenCR, open_serial
from mecanum_kinematics import MecanumGeometry
from mecanum_kinematics.drive_node import MecanumDriveNode
from mecanum_kinematics.ros_convert import qos_profile

GEOMETRY = MecanumGeometry(0.04, 0.10, 0.12)  # the defaults of mecanum_drive and virtual_opencr
TWIST = (0.10, 0.05, 0.30)
VELOCITY_TOLERANCE_RAD_S = 0.05  # the servo's 0.229 rpm velocity unit is 0.024 rad/s


def overrides(**values: Any) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


class Graph:
    """The drive and hw nodes and a probe that drives /cmd_vel and records /joint_states."""

    def __init__(
        self, h: RosHarness, port: str, *, drive_timeout_s: float, hw_timeout_s: float
    ) -> None:
        self.h = h
        self.drive = h.add(
            MecanumDriveNode(
                context=h.context,
                parameter_overrides=overrides(cmd_timeout=drive_timeout_s, command_rate=50.0),
            )
        )
        self.hw = h.add(
            MecanumHwNode(
                context=h.context,
                parameter_overrides=overrides(
                    port=port, cmd_timeout=hw_timeout_s, reconnect_period=0.2
                ),
            )
        )
        self.probe = h.node("probe")
        self.joints: list[tuple[float, JointState]] = []
        # The contract's QoS (state topics are best effort): a reliable reader would get nothing.
        self.probe.create_subscription(
            JointState,
            "/joint_states",
            lambda m: self.joints.append((time.monotonic(), m)),
            qos_profile(JOINT_STATES.qos),
        )
        self.cmd = self.probe.create_publisher(Twist, "/cmd_vel", qos_profile(CMD_VEL.qos))
        assert h.spin_until(lambda: self.cmd.get_subscription_count() > 0 and bool(self.joints))

    def send(self, twist: tuple[float, float, float]) -> None:
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = twist
        self.cmd.publish(msg)

    def velocities(self) -> np.ndarray:
        return np.array(self.joints[-1][1].velocity)

    def drive_until_matching(self, twist: tuple[float, float, float], timeout_s: float) -> bool:
        """Send ``twist`` until a fresh /joint_states shows the expected wheel speeds."""
        expected = GEOMETRY.wheel_speeds_from_twist(twist)
        start = time.monotonic()
        while time.monotonic() < start + timeout_s:
            self.send(twist)
            self.h.spin_for(0.02)
            fresh = self.joints and self.joints[-1][0] > start
            if fresh and np.allclose(self.velocities(), expected, atol=VELOCITY_TOLERANCE_RAD_S):
                return True
        return False


@pytest.fixture
def board() -> Iterator[VirtualOpenCR]:
    device = VirtualOpenCR()
    yield device
    device.stop()


def test_twist_turns_the_simulated_wheels_as_the_kinematics_say(board: VirtualOpenCR) -> None:
    with ros_harness() as h:
        graph = Graph(h, board.path, drive_timeout_s=0.5, hw_timeout_s=0.5)
        expected = GEOMETRY.wheel_speeds_from_twist(TWIST)
        assert graph.drive_until_matching(TWIST, timeout_s=5.0), (
            f"wheels {graph.velocities()} never reached {expected}"
        )
        # And they hold it: a second of samples agree, wheel by wheel.
        start = time.monotonic()
        while time.monotonic() - start < 1.0:
            graph.send(TWIST)
            h.spin_for(0.02)
        recent = np.array([m.velocity for t, m in graph.joints if t > start + 0.1])
        assert len(recent) > 50  # about 100 Hz
        np.testing.assert_allclose(recent.mean(axis=0), expected, atol=VELOCITY_TOLERANCE_RAD_S)
        # Positions integrate the velocities (continuous, not wrapped).
        first, last = graph.joints[0][1], graph.joints[-1][1]
        assert np.all(np.sign(np.array(last.position) - first.position) == np.sign(expected))


def test_killing_the_command_stream_stops_the_wheels_within_the_timeout(
    board: VirtualOpenCR,
) -> None:
    drive_timeout_s = 0.3
    with ros_harness() as h:
        graph = Graph(h, board.path, drive_timeout_s=drive_timeout_s, hw_timeout_s=0.5)
        assert graph.drive_until_matching(TWIST, timeout_s=5.0)
        stopped_at = time.monotonic()  # the last /cmd_vel
        assert h.spin_until(
            lambda: bool(np.all(np.abs(graph.velocities()) < VELOCITY_TOLERANCE_RAD_S)),
            timeout_s=3.0,
        )
        took = graph.joints[-1][0] - stopped_at
        # The drive's time-out, plus the servos' deceleration and a few 10 ms cycles.
        assert took < drive_timeout_s + 0.4, f"wheels stopped {took:.2f} s after the last command"


def test_the_firmware_timeout_stops_the_wheels_when_the_pi_goes_silent(
    board: VirtualOpenCR,
) -> None:
    board_timeout_s = 0.3
    with ros_harness() as h:
        graph = Graph(h, board.path, drive_timeout_s=5.0, hw_timeout_s=board_timeout_s)
        assert graph.drive_until_matching(TWIST, timeout_s=5.0)
        # The Pi hangs: the hw node's timers stop, its port stays open, nothing more is sent.
        for timer in graph.hw.timers:
            timer.cancel()
        silent_at = time.monotonic()
        # Watch the board from a second opener of the pty, with READs only (a READ does not
        # restart the board's command time-out; only goal writes do).
        observer = OpenCR(open_serial(board.path), response_timeout_s=0.05)
        try:
            while True:
                state = observer.read_state()
                elapsed = time.monotonic() - silent_at
                if np.all(np.abs(state.wheel_velocity_rad_s) < VELOCITY_TOLERANCE_RAD_S):
                    break
                assert elapsed < board_timeout_s + 1.0, "the board never stopped the wheels"
                time.sleep(0.005)
        finally:
            observer.close()
        report(
            "Pi silent, the board's own time-out stopped the wheels after",
            f"{elapsed:.2f} s (board cmd_timeout {board_timeout_s} s)",
        )
        assert state.status & ct.BoardStatus.CMD_TIMEOUT
        assert elapsed >= board_timeout_s - 0.05, f"stopped after {elapsed:.2f} s: too early"
        assert state.timeout_count >= 1


def test_an_unplugged_and_replugged_port_is_survived(tmp_path: Path) -> None:
    link = tmp_path / "ttyOPENCR"
    first = VirtualOpenCR()
    symlink_to(link, first.path)
    second: VirtualOpenCR | None = None
    try:
        with ros_harness() as h:
            graph = Graph(h, str(link), drive_timeout_s=0.5, hw_timeout_s=0.5)
            assert graph.drive_until_matching(TWIST, timeout_s=5.0)
            first.stop()  # unplugged
            for _ in range(25):
                graph.send(TWIST)
                h.spin_for(0.02)
            count = len(graph.joints)
            for _ in range(25):
                graph.send(TWIST)
                h.spin_for(0.02)
            assert len(graph.joints) == count, "states published with the board unplugged"
            assert not graph.hw._driver.connected

            second = VirtualOpenCR()  # plugged in again: a new pty behind the same path
            symlink_to(link, second.path)
            resumed = graph.drive_until_matching(TWIST, timeout_s=5.0)
            assert resumed, f"did not resume: {graph.hw._driver.last_problem}"
            assert len(graph.joints) > count
            assert graph.hw._driver.counters.connects == 2
    finally:
        first.stop()
        if second is not None:
            second.stop()
