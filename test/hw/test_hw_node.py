"""The mecanum_hw node in-process over real DDS, against the Python fake board on a pty."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")

from diagnostic_msgs.msg import DiagnosticArray
from helpers.fake_opencr import FakeOpenCR
from helpers.ros import ros_harness
from helpers.virtual_opencr import symlink_to
from rclpy.parameter import Parameter
from sensor_msgs.msg import BatteryState, Imu, JointState
from std_srvs.srv import SetBool

from mecanum_description.interfaces import IMU, JOINT_STATES
from mecanum_hw.hw_node import MecanumHwNode
from mecanum_kinematics import ParameterError
from mecanum_kinematics.ros_convert import qos_profile

NAMES = ["wheel_fl_joint", "wheel_fr_joint", "wheel_rl_joint", "wheel_rr_joint"]


def overrides(**values: Any) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


class Probe:
    def __init__(self, h: Any) -> None:
        self.node = h.node("probe")
        self.joints: list[JointState] = []
        self.imu: list[Imu] = []
        self.battery: list[BatteryState] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.node.create_subscription(
            JointState, "/joint_states", self.joints.append, qos_profile(JOINT_STATES.qos)
        )
        self.node.create_subscription(Imu, "/imu", self.imu.append, qos_profile(IMU.qos))
        self.node.create_subscription(BatteryState, "/battery_state", self.battery.append, 100)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 10)
        self.cmd = self.node.create_publisher(JointState, "/wheel_commands", 10)

    def command(self, speeds: list[float], *, age_s: float = 0.0) -> None:
        msg = JointState()
        now = self.node.get_clock().now().nanoseconds * 1e-9 - age_s
        msg.header.stamp.sec = int(now)
        msg.header.stamp.nanosec = int((now % 1.0) * 1e9)
        msg.name = NAMES
        msg.velocity = [float(s) for s in speeds]
        self.cmd.publish(msg)


def _node(h: Any, port: str, **params: Any) -> MecanumHwNode:
    defaults = {"port": port, "response_timeout": 0.03, "reconnect_period": 0.1}
    node = MecanumHwNode(context=h.context, parameter_overrides=overrides(**{**defaults, **params}))
    return h.add(node)


def test_commands_turn_the_wheels_and_states_are_published() -> None:
    board = FakeOpenCR(battery_mv=11700)
    try:
        with ros_harness() as h:
            probe = Probe(h)
            _node(h, board.path, diagnostics_period=0.2)
            assert h.spin_until(lambda: len(probe.joints) > 0)
            last = probe.joints[-1]
            assert list(last.name) == NAMES
            assert h.spin_until(lambda: probe.cmd.get_subscription_count() > 0)

            def moving() -> bool:
                probe.command([1.0, -2.0, 3.0, -4.0])
                v = probe.joints[-1].velocity
                return np.allclose(v, [1.0, -2.0, 3.0, -4.0])

            assert h.spin_until(moving, timeout_s=5.0)
            positions = np.array(probe.joints[-1].position)
            h.spin_for(0.2)
            probe.command([1.0, -2.0, 3.0, -4.0])
            h.spin_for(0.1)
            assert probe.joints[-1].position[0] > positions[0]  # encoders integrate
            assert probe.imu and probe.imu[-1].header.frame_id == "imu_link"
            assert probe.imu[-1].linear_acceleration.z == pytest.approx(9.81, abs=1e-3)
            assert probe.battery[-1].voltage == pytest.approx(11.7)
            assert (
                probe.battery[-1].power_supply_technology
                == BatteryState.POWER_SUPPLY_TECHNOLOGY_LIPO
            )
            assert h.spin_until(lambda: len(probe.diagnostics) > 0)
            names = [s.name for s in probe.diagnostics[-1].status]
            assert "mecanum_hw: link" in names and "mecanum_hw: servo wheel_rr_joint" in names
            assert board.field("heartbeat") > 10  # a fresh heartbeat every cycle
    finally:
        board.close()


def test_stale_commands_are_not_sent() -> None:
    board = FakeOpenCR()
    try:
        with ros_harness() as h:
            probe = Probe(h)
            _node(h, board.path, cmd_timeout=0.2)
            assert h.spin_until(lambda: probe.cmd.get_subscription_count() > 0 and probe.joints)
            for _ in range(20):
                probe.command([2.0, 2.0, 2.0, 2.0], age_s=0.5)
                h.spin_for(0.01)
            assert board.field("goal_velocity") == (0, 0, 0, 0)
            assert np.allclose(probe.joints[-1].velocity, 0.0)
    finally:
        board.close()


def test_motor_power_service_switches_torque() -> None:
    board = FakeOpenCR()
    try:
        with ros_harness() as h:
            probe = Probe(h)
            _node(h, board.path)
            assert h.spin_until(lambda: len(probe.joints) > 0)
            client = probe.node.create_client(SetBool, "/motor_power")
            assert h.spin_until(client.service_is_ready)
            future = client.call_async(SetBool.Request(data=False))
            assert h.spin_until(future.done)
            assert future.result().success and future.result().message == "torque off"
            assert board.field("torque_enable") == 0
            future = client.call_async(SetBool.Request(data=True))
            assert h.spin_until(future.done)
            assert board.field("torque_enable") == 1
    finally:
        board.close()


def test_unplugged_port_stops_states_and_replug_resumes(tmp_path: Path) -> None:
    link = tmp_path / "ttyOPENCR"
    first = FakeOpenCR()
    symlink_to(link, first.path)
    second = None
    try:
        with ros_harness() as h:
            probe = Probe(h)
            node = _node(h, str(link))
            assert h.spin_until(lambda: len(probe.joints) > 5)
            first.close()
            h.spin_for(0.3)
            count = len(probe.joints)
            h.spin_for(0.5)
            assert len(probe.joints) == count  # nothing published while unplugged
            assert not node._driver.connected

            second = FakeOpenCR()
            symlink_to(link, second.path)
            assert h.spin_until(lambda: len(probe.joints) > count + 5, timeout_s=3.0)
            # Service while connected works again.
            client = probe.node.create_client(SetBool, "/motor_power")
            assert h.spin_until(client.service_is_ready)
    finally:
        first.close()
        if second is not None:
            second.close()


def test_missing_port_does_not_stop_the_node_and_service_says_why(tmp_path: Path) -> None:
    with ros_harness() as h:
        probe = Probe(h)
        node = _node(h, str(tmp_path / "nothing"))
        assert h.spin_until(lambda: node._driver.counters.failed_connects >= 2)
        client = probe.node.create_client(SetBool, "/motor_power")
        assert h.spin_until(client.service_is_ready)
        future = client.call_async(SetBool.Request(data=True))
        assert h.spin_until(future.done)
        assert not future.result().success
        assert "not connected" in future.result().message
        assert "cannot open serial port" in future.result().message
        assert probe.joints == []


@pytest.mark.parametrize(
    ("name", "value"), [("rate", 0.0), ("device_id", 300), ("cmd_timeout", 0.0)]
)
def test_bad_parameter_refuses_to_start_naming_it(name: str, value: object) -> None:
    with ros_harness() as h, pytest.raises(ParameterError, match=name):
        MecanumHwNode(context=h.context, parameter_overrides=overrides(**{name: value}))
