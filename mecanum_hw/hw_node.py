"""``mecanum_hw``: /wheel_commands -> OpenCR, OpenCR -> /joint_states, /imu, /battery_state.

A thin adapter over :class:`mecanum_hw.driver.HwDriver`, which holds the polling and reconnect
logic; this file converts messages and wires the timers and the ``/motor_power`` service.
"""

from __future__ import annotations

import math
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import BatteryState, Imu, JointState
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
from mecanum_hw.diagnostics import Level
from mecanum_hw.driver import CommandVerdict, HwDriver
from mecanum_hw.errors import HwError
from mecanum_kinematics.noise import ImuNoise
from mecanum_kinematics.ros_convert import fill_imu, qos_profile, stamp_to_seconds
from mecanum_kinematics.ros_main import spin_node
from mecanum_kinematics.ros_params import declare_node_params


class MecanumHwNode(Node):
    """The real robot's wheels, IMU and battery behind the same topics as the simulator."""

    def __init__(self, *, port_factory: hw.PortFactory | None = None, **node_kwargs: Any) -> None:
        super().__init__("mecanum_hw", **node_kwargs)
        self._config = declare_node_params(self, hw.HwConfig)
        # The OpenCR gyro's variance at the poll rate, from robot.yaml's estimation: section.
        self._gyro_var = ImuNoise().mean_rate_var(1.0 / self._config.rate_hz)
        extra = {} if port_factory is None else {"port_factory": port_factory}
        self._driver = HwDriver(self._config, **extra)
        self._joint_pub = self.create_publisher(
            JointState, JOINT_STATES.name, qos_profile(JOINT_STATES.qos)
        )
        self._imu_pub = self.create_publisher(Imu, IMU.name, qos_profile(IMU.qos))
        self._battery_pub = self.create_publisher(
            BatteryState, BATTERY_STATE.name, qos_profile(BATTERY_STATE.qos)
        )
        self._diag_pub = self.create_publisher(
            DiagnosticArray, DIAGNOSTICS.name, qos_profile(DIAGNOSTICS.qos)
        )
        self.create_subscription(
            JointState, WHEEL_COMMANDS.name, self._on_command, qos_profile(WHEEL_COMMANDS.qos)
        )
        self.create_service(SetBool, MOTOR_POWER.name, self._on_motor_power)
        self.create_timer(1.0 / self._config.rate_hz, self._on_tick)
        self.create_timer(self._config.diagnostics_period_s, self._publish_diagnostics)

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_command(self, msg: JointState) -> None:
        try:
            speeds = hw.command_from_joint_state(msg.name, msg.velocity, self._config.joint_names)
        except HwError as err:
            self.get_logger().warning(f"ignored /wheel_commands: {err}", throttle_duration_sec=5.0)
            return
        verdict = self._driver.on_command(
            speeds, stamp_s=stamp_to_seconds(msg.header.stamp), now_s=self._now_s()
        )
        if verdict is not CommandVerdict.ACCEPTED:
            self.get_logger().warning(
                f"{WHEEL_COMMANDS.name} {verdict.value}; sending zeros", throttle_duration_sec=2.0
            )

    def _on_tick(self) -> None:
        result = self._driver.step(self._now_s())
        log = self.get_logger()
        for event in result.events:  # one call site per severity: rclpy insists
            if event.level is Level.OK:
                log.info(event.message)
            elif event.level is Level.WARN:
                log.warning(event.message)
            else:
                log.error(event.message)
        if result.state is not None:
            self._publish_state(result.state)

    def _publish_state(self, state: ct.BoardState) -> None:
        stamp = self.get_clock().now().to_msg()
        joints = JointState()
        joints.header.stamp = stamp
        joints.name = list(self._config.joint_names)
        joints.position = [float(v) for v in state.wheel_position_rad]
        joints.velocity = [float(v) for v in state.wheel_velocity_rad_s]
        joints.effort = [float(v) * DEFAULT_ROBOT.servo.stall_torque_nm for v in state.wheel_load]
        self._joint_pub.publish(joints)
        w, x, y, z = (float(v) for v in state.orientation_wxyz)
        imu = Imu()
        imu.header.frame_id = self._config.imu_frame
        fill_imu(
            imu,
            stamp=stamp,
            orientation_xyzw=(x, y, z, w),
            gyro_rad_s=state.gyro_rad_s,
            accel_m_s2=state.accel_m_s2,
            gyro_var=self._gyro_var,
        )
        self._imu_pub.publish(imu)
        low = bool(state.status & ct.BoardStatus.LOW_BATTERY)
        battery = BatteryState(
            voltage=float(state.battery_v),
            current=math.nan,
            charge=math.nan,
            capacity=math.nan,
            design_capacity=hw.LIPO_3S_DESIGN_CAPACITY_AH,
            percentage=ct.battery_fraction(state.battery_v),
            power_supply_status=BatteryState.POWER_SUPPLY_STATUS_DISCHARGING,
            power_supply_health=BatteryState.POWER_SUPPLY_HEALTH_DEAD
            if low
            else BatteryState.POWER_SUPPLY_HEALTH_GOOD,
            power_supply_technology=BatteryState.POWER_SUPPLY_TECHNOLOGY_LIPO,
            present=True,
        )
        battery.header.stamp = stamp
        self._battery_pub.publish(battery)

    def _publish_diagnostics(self) -> None:
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        for item in self._driver.diagnostics():
            status = DiagnosticStatus(
                level=bytes([int(item.level)]),
                name=item.name,
                message=item.message,
                hardware_id=f"opencr:{self._config.port}",
            )
            status.values = [KeyValue(key=k, value=v) for k, v in item.values]
            array.status.append(status)
        self._diag_pub.publish(array)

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
    return spin_node(MecanumHwNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
