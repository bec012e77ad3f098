"""Hardware in the loop with servo faults injected by virtual_opencr: a dead servo, a bus
watchdog trip (the board's loop stalled), a servo supply blip, and the board's slow start-up.

The firmware core runs on simulated XL430s that answer sync reads as the real bus does with
Dynamixel2Arduino (in order, stopping at a silent servo); mecanum_hw is the real node on a pty.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")

from helpers.ros import RosHarness, ros_harness
from helpers.virtual_opencr import VirtualOpenCR
from std_srvs.srv import SetBool
from test_hil_faults import GOALS, Rig


def _diag(rig: Rig, name: str) -> tuple[int, str] | None:
    for array in reversed(rig.diagnostics):
        for status in array.status:
            if status.name == name:
                return status.level[0], status.message
    return None


def _motor_power(h: RosHarness, rig: Rig, on: bool) -> SetBool.Response:
    client = rig.probe.create_client(SetBool, "/motor_power")
    assert h.spin_until(client.service_is_ready, timeout_s=5.0)
    future = client.call_async(SetBool.Request(data=on))
    assert h.spin_until(future.done, timeout_s=5.0)
    return future.result()


def _stopped(rig: Rig, since: float) -> bool:
    fresh = rig.fresh_joints(since)
    return len(fresh) > 5 and np.allclose(fresh[-1].velocity, 0.0, atol=0.05)


def test_a_dead_servo_is_reported_per_wheel_and_the_robot_stops() -> None:
    board = VirtualOpenCR("--servo-dead-after", "1:2.0")
    try:
        with ros_harness() as h:
            rig = Rig(h, board.path)
            assert rig.wheels_follow(timeout_s=5.0)
            assert h.spin_until(
                lambda: (_diag(rig, "mecanum_hw: servo wheel_fr_joint") or (0, ""))[0] == 2,
                timeout_s=5.0,
            )
            _, message = _diag(rig, "mecanum_hw: servo wheel_fr_joint")  # type: ignore[misc]
            assert "not answering" in message
            assert (_diag(rig, "mecanum_hw: servo wheel_fl_joint") or (9, ""))[0] == 0
            # The other three are still read: their velocities come down to zero as the Pi
            # sends zeros (FR's stays at its last good value).
            start = time.monotonic()

            def three_stopped() -> bool:
                fresh = rig.fresh_joints(start)
                return len(fresh) > 5 and np.allclose(
                    [fresh[-1].velocity[i] for i in (0, 2, 3)], 0.0, atol=0.05
                )

            assert h.spin_until(three_stopped, timeout_s=3.0)
            assert (_diag(rig, "mecanum_hw: drive") or (0, ""))[0] == 2
            response = _motor_power(h, rig, True)
            assert not response.success and "still not answering" in response.message
    finally:
        board.stop()


def test_a_watchdog_trip_is_reported_and_motor_power_on_recovers() -> None:
    board = VirtualOpenCR("--stall-after", "2.0:300")
    try:
        with ros_harness() as h:
            rig = Rig(h, board.path, lost_after=100, response_timeout=0.1)
            assert rig.wheels_follow(timeout_s=5.0)
            assert h.spin_until(
                lambda: "lost torque" in (_diag(rig, "mecanum_hw: board") or (0, ""))[1],
                timeout_s=6.0,
            )
            assert _stopped(rig, time.monotonic() - 0.3) or h.spin_until(
                lambda: _stopped(rig, time.monotonic() - 0.3), timeout_s=2.0
            )
            assert _motor_power(h, rig, True).success
            assert rig.wheels_follow(timeout_s=5.0)
    finally:
        board.stop()


def test_a_servo_supply_blip_is_reported_and_motor_power_on_recovers() -> None:
    board = VirtualOpenCR("--servo-blip-after", "2:2.0")
    try:
        with ros_harness() as h:
            rig = Rig(h, board.path)
            assert rig.wheels_follow(timeout_s=5.0)
            assert h.spin_until(
                lambda: (
                    "torque lost" in (_diag(rig, "mecanum_hw: servo wheel_rl_joint") or (0, ""))[1]
                ),
                timeout_s=6.0,
            )
            assert _motor_power(h, rig, True).success
            assert rig.wheels_follow(timeout_s=5.0)
    finally:
        board.stop()


def test_the_node_waits_for_the_boards_start_up() -> None:
    board = VirtualOpenCR("--start-up-ms", "2500")
    try:
        with ros_harness() as h:
            start = time.monotonic()
            rig = Rig(h, board.path)
            # The board answers at once: states flow while it starts, wheels held still.
            assert h.spin_until(lambda: len(rig.joints) > 10, timeout_s=5.0)
            assert rig.joints[0][0] - start < 2.0
            assert all(np.allclose(m.velocity, 0.0, atol=0.05) for _, m in rig.joints)
            assert rig.wheels_follow(timeout_s=8.0)
            follow_s = time.monotonic() - start
            assert follow_s > 2.0, f"drove after {follow_s:.1f} s, before start-up ended"
            assert np.allclose(rig.goals, GOALS)
    finally:
        board.stop()
