"""Hardware in the loop with faults injected by virtual_opencr: a noisy link, a silent board,
the board's own unplug/replug, and a low battery. mecanum_hw must ride them all out.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")

from diagnostic_msgs.msg import DiagnosticArray
from helpers.ros import RosHarness, ros_harness
from helpers.virtual_opencr import VirtualOpenCR
from rclpy.parameter import Parameter
from sensor_msgs.msg import BatteryState, JointState

from mecanum_description.interfaces import BATTERY_STATE, DIAGNOSTICS, JOINT_STATES, WHEEL_COMMANDS
from mecanum_hw.hw_node import MecanumHwNode
from mecanum_kinematics.ros_convert import qos_profile

NAMES = ["wheel_fl_joint", "wheel_fr_joint", "wheel_rl_joint", "wheel_rr_joint"]
GOALS = [1.0, -1.5, 2.0, -2.5]


def overrides(**values: Any) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


class Rig:
    """The hw node alone, with a probe that commands the wheels and records the outputs."""

    def __init__(self, h: RosHarness, port: str, **params: Any) -> None:
        self.h = h
        settings = {"port": port, "reconnect_period": 0.2, "diagnostics_period": 0.2, **params}
        self.hw = h.add(MecanumHwNode(context=h.context, parameter_overrides=overrides(**settings)))
        self.probe = h.node("probe")
        self.joints: list[tuple[float, JointState]] = []
        self.battery: list[BatteryState] = []
        self.diagnostics: list[DiagnosticArray] = []
        # The contract's QoS (state topics are best effort): a reliable reader would get nothing.
        self.probe.create_subscription(
            JointState,
            "/joint_states",
            lambda m: self.joints.append((time.monotonic(), m)),
            qos_profile(JOINT_STATES.qos),
        )
        self.probe.create_subscription(
            BatteryState, "/battery_state", self.battery.append, qos_profile(BATTERY_STATE.qos)
        )
        self.probe.create_subscription(
            DiagnosticArray, "/diagnostics", self.diagnostics.append, qos_profile(DIAGNOSTICS.qos)
        )
        self.cmd = self.probe.create_publisher(
            JointState, "/wheel_commands", qos_profile(WHEEL_COMMANDS.qos)
        )
        self.probe.create_timer(0.02, self._command)
        self.goals = GOALS

    def _command(self) -> None:
        msg = JointState()
        msg.header.stamp = self.probe.get_clock().now().to_msg()
        msg.name = NAMES
        msg.velocity = [float(v) for v in self.goals]
        self.cmd.publish(msg)

    def fresh_joints(self, since: float) -> list[JointState]:
        return [m for t, m in self.joints if t > since]

    def wheels_follow(self, timeout_s: float) -> bool:
        start = time.monotonic()

        def ok() -> bool:
            fresh = self.fresh_joints(start)
            return bool(fresh) and np.allclose(fresh[-1].velocity, self.goals, atol=0.05)

        return self.h.spin_until(ok, timeout_s=timeout_s)


def test_a_noisy_link_is_counted_and_ridden_out() -> None:
    board = VirtualOpenCR("--corrupt-rate", "0.001", "--drop-rate", "0.001", "--seed", "7")
    try:
        with ros_harness() as h:
            # The link counts as lost after 20 failed cycles in a row (0.2 s), not the default 5:
            # the noise (0.1 % of bytes) never fails 20 cycles in a row, while a busy CI machine
            # that holds this process up for 50 ms would otherwise read as a lost link.
            rig = Rig(h, board.path, lost_after=20)
            assert rig.wheels_follow(timeout_s=5.0), rig.hw._driver.counters
            start = time.monotonic()
            h.spin_for(3.0)
            rate = len(rig.fresh_joints(start)) / 3.0
            link = rig.hw._driver.counters.link
            # About one frame in three meets a bad byte, and is dropped or retried.
            assert link.bad_frames + link.timeouts > 10, link
            assert link.retries > 10, link
            # 100 Hz nominal; the bound leaves room for a machine busy with other tests.
            assert rate > 30.0, f"only {rate:.0f} states/s through the noise"
            assert rig.hw._driver.counters.connects == 1, rig.hw._driver.counters
            assert np.allclose(rig.fresh_joints(start)[-1].velocity, GOALS, atol=0.05)
            values = {kv.key: kv.value for kv in rig.diagnostics[-1].status[0].values}
            assert int(values["bad_frames"]) + int(values["timeouts"]) > 10
    finally:
        board.stop()


def test_a_silent_board_is_reported_and_the_same_port_reopened() -> None:
    board = VirtualOpenCR()
    try:
        with ros_harness() as h:
            rig = Rig(h, board.path, lost_after=5)
            assert rig.wheels_follow(timeout_s=5.0)
            board.signal(signal.SIGUSR1)  # silence
            assert h.spin_until(lambda: not rig.hw._driver.connected, timeout_s=3.0)
            silent = time.monotonic()
            h.spin_for(0.5)
            assert not rig.fresh_joints(silent + 0.1)
            board.signal(signal.SIGUSR1)  # answering again
            assert rig.wheels_follow(timeout_s=5.0)
            assert rig.hw._driver.counters.connects == 2
    finally:
        board.stop()


def test_the_boards_own_unplug_and_replug_behind_a_stable_link(tmp_path: Path) -> None:
    link = tmp_path / "ttyACM0"
    board = VirtualOpenCR("--link", str(link), "--replug-delay", "0.5")
    try:
        with ros_harness() as h:
            rig = Rig(h, str(link))
            assert rig.wheels_follow(timeout_s=5.0)
            board.signal(signal.SIGUSR2)  # USB unplugged; a new pty comes after 0.5 s
            assert h.spin_until(lambda: not rig.hw._driver.connected, timeout_s=3.0)
            assert rig.wheels_follow(timeout_s=5.0), rig.hw._driver.last_problem
            assert rig.hw._driver.counters.connects == 2
    finally:
        board.stop()


def test_low_battery_stops_the_wheels_and_says_so() -> None:
    board = VirtualOpenCR("--battery-mv", "10000")
    try:
        with ros_harness() as h:
            rig = Rig(h, board.path)

            def reported() -> bool:
                return bool(rig.battery) and (
                    rig.battery[-1].power_supply_health == BatteryState.POWER_SUPPLY_HEALTH_DEAD
                )

            assert h.spin_until(reported, timeout_s=10.0)
            assert rig.battery[-1].voltage == pytest.approx(10.0, abs=0.05)
            h.spin_for(0.5)
            assert np.allclose(rig.joints[-1][1].velocity, 0.0, atol=0.05)  # goals ignored
            board_status = {s.name: s for s in rig.diagnostics[-1].status}["mecanum_hw: board"]
            assert board_status.level == bytes([2])
            assert "low battery" in board_status.message
    finally:
        board.stop()
