"""``mecanum_hw``: /wheel_commands -> OpenCR, OpenCR -> /joint_states, /imu, /battery_state.

A thin adapter over :class:`mecanum_hw.driver.HwDriver`, which holds the polling and reconnect
logic; this file converts messages and wires the timers and the ``/motor_power`` service.
"""

from __future__ import annotations

import sys
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import BatteryState, Imu, JointState
from std_msgs.msg import Header
from std_srvs.srv import SetBool

from mecanum_description import DEFAULT_ROBOT
from mecanum_description.interfaces import (
    BATTERY_STATE,
    DIAGNOSTICS,
    IMU,
    JOINT_STATES,
    MOTOR_POWER,
    WHEEL_COMMANDS,
)
from mecanum_hw import control_table as ct
from mecanum_hw import driver as hw
from mecanum_hw.driver import CommandVerdict, HwDriver
from mecanum_hw.errors import HwError
from mecanum_kinematics.noise import ImuNoise
from mecanum_kinematics.ros_convert import (
    battery_message,
    contract_publisher,
    contract_subscription,
    diagnostic_array,
    diagonal_3x3,
    fill_imu,
    joint_state_fields,
    joint_state_message,
)
from mecanum_kinematics.ros_main import log_at_level, spin_node
from mecanum_kinematics.ros_params import declare_node_params


class MecanumHwNode(Node):
    """The real robot's wheels, IMU and battery behind the same topics as the simulator."""

    def __init__(self, *, port_factory: hw.PortFactory | None = None, **node_kwargs: Any) -> None:
        super().__init__("mecanum_hw", **node_kwargs)
        self._config = declare_node_params(self, hw.HwConfig)
        gyro_var = ImuNoise().mean_rate_var(1.0 / self._config.rate_hz)  # robot.yaml
        header, gyro_cov = Header(frame_id=self._config.imu_frame), diagonal_3x3(gyro_var)
        self._imu = Imu(header=header, angular_velocity_covariance=gyro_cov)  # refilled per cycle
        extra = {} if port_factory is None else {"port_factory": port_factory}
        self._driver = HwDriver(self._config, **extra)
        self._joint_pub = contract_publisher(self, JointState, JOINT_STATES)
        self._imu_pub = contract_publisher(self, Imu, IMU)
        self._battery_pub = contract_publisher(self, BatteryState, BATTERY_STATE)
        self._battery_gate = hw.BatteryGate(self._config.battery_period_s)
        self._diag_pub = contract_publisher(self, DiagnosticArray, DIAGNOSTICS)
        contract_subscription(self, JointState, WHEEL_COMMANDS, self._on_command, raw=True)
        self.create_service(SetBool, MOTOR_POWER.name, self._on_motor_power)
        self.create_timer(1.0 / self._config.rate_hz, self._on_tick)
        self.create_timer(self._config.diagnostics_period_s, self._publish_diagnostics)

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_command(self, raw: bytes) -> None:
        msg = joint_state_fields(raw)  # read in place: no message conversion
        try:
            speeds = hw.command_from_joint_state(
                msg.names, msg.velocities, self._config.joint_names
            )
        except HwError as err:
            self.get_logger().warning(f"ignored /wheel_commands: {err}", throttle_duration_sec=5.0)
            return
        verdict = self._driver.on_command(speeds, stamp_s=msg.stamp_s, now_s=self._now_s())
        if verdict is not CommandVerdict.ACCEPTED:
            self.get_logger().warning(
                f"{WHEEL_COMMANDS.name} {verdict.value}; sending zeros", throttle_duration_sec=2.0
            )

    def _on_tick(self) -> None:
        result = self._driver.step(self._now_s())
        for event in result.events:
            log_at_level(self, int(event.level), event.message)
        if result.state is not None:
            self._publish_state(result.state)

    def _publish_state(self, state: ct.BoardState) -> None:
        now = self.get_clock().now()
        stamp = now.to_msg()
        self._joint_pub.publish(joint_state_message(
            stamp=stamp, names=self._config.joint_names, position_rad=state.wheel_position_rad,
            velocity_rad_s=state.wheel_velocity_rad_s,
            effort_nm=[v * DEFAULT_ROBOT.servo.stall_torque_nm for v in state.wheel_load],
        ))  # fmt: skip
        w, x, y, z = state.orientation_wxyz
        self._imu_pub.publish(fill_imu(
            self._imu, stamp=stamp, orientation_xyzw=(x, y, z, w),
            gyro_rad_s=state.gyro_rad_s, accel_m_s2=state.accel_m_s2,
        ))  # fmt: skip
        self._publish_battery(state, stamp, now.nanoseconds * 1e-9)

    def _publish_battery(self, state: ct.BoardState, stamp: Time, now_s: float) -> None:
        low = ct.BoardStatus.LOW_BATTERY in state.status
        if self._battery_gate.due(now_s, low=low):
            voltage, fraction = state.battery_v, ct.battery_fraction(state.battery_v)
            self._battery_pub.publish(battery_message(
                stamp=stamp, voltage_v=voltage, fraction=fraction, low=low,
                design_capacity_ah=hw.LIPO_3S_DESIGN_CAPACITY_AH,
            ))  # fmt: skip

    def _publish_diagnostics(self) -> None:
        self._diag_pub.publish(
            diagnostic_array(
                self._driver.diagnostics(),
                stamp=self.get_clock().now().to_msg(),
                hardware_id=f"opencr:{self._config.port}",
            )
        )

    def _on_motor_power(
        self, request: SetBool.Request, response: SetBool.Response
    ) -> SetBool.Response:
        try:
            response.message = self._driver.set_torque(bool(request.data))
            response.success = True
        except HwError as err:
            response.success = False
            response.message = str(err)
        return response

    def destroy_node(self) -> None:
        """Stop the wheels and close the port, then destroy the node."""
        self._driver.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Console script ``mecanum_hw``."""
    return spin_node(MecanumHwNode, args or sys.argv, usage=hw.HW_PARAMS)


if __name__ == "__main__":
    sys.exit(main())
