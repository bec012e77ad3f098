"""The drive logic behind the ``mecanum_drive`` node: twist commands -> limited wheel commands.

Pure: no rclpy. The node feeds it commands and clock readings; it answers with what the wheels
must do now. A command that is not finite or is absurdly large is refused and counts as no
command at all, so the wheels never see a non-finite value; with no valid command for
``cmd_timeout_s`` the wheels are commanded to zero.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_description import DEFAULT_ROBOT
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.odometry import OdometryCalibration, Pose2D
from mecanum_kinematics.params import ParamSpec, ParamValue

FloatArray = NDArray[np.float64]


class ImuHeading(enum.Enum):
    """What of the IMU's message gives the odometry's heading changes (``imu_heading``)."""

    GYRO_RATE = "gyro_rate"
    """``angular_velocity.z`` integrated by stamps (trapezoid between messages)."""
    ORIENTATION = "orientation"
    """Change of the yaw of ``orientation``, which the IMU integrated on board at its own rate."""


@dataclass(frozen=True)
class DriveConfig:
    """Limits and time-out of the drive.

    Attributes:
        geometry: Wheel radius and spacing.
        max_wheel_speed_rad_s: Largest |wheel speed| sent to a wheel.
        max_linear_speed_m_s: Largest |(vx, vy)|.
        max_angular_speed_rad_s: Largest |wz|.
        cmd_timeout_s: With no valid command for this long the wheels are commanded to zero.
        max_abs_component: A command component above this (in SI units) is refused as absurd.
        odometry_calibration: Per-axis factors of the wheel odometry.
        use_imu_heading: Take the odometry's heading from the IMU.
        imu_heading: Which part of the IMU's message gives it.
        initial_pose: Pose of the odometry at start and after a reset, m and rad.
        imu_timeout_s: Longest wait (wall clock) for the gyro sample covering a wheel sample
            before the wheels' heading is used, s.
    """

    geometry: MecanumGeometry
    max_wheel_speed_rad_s: float = DEFAULT_ROBOT.servo.velocity_limit_rad_s
    max_linear_speed_m_s: float = DEFAULT_ROBOT.limits.max_linear_speed_m_s
    max_angular_speed_rad_s: float = DEFAULT_ROBOT.limits.max_angular_speed_rad_s
    cmd_timeout_s: float = 0.5
    max_abs_component: float = 1e3
    odometry_calibration: OdometryCalibration = field(default_factory=OdometryCalibration)
    use_imu_heading: bool = False
    imu_heading: ImuHeading = ImuHeading.GYRO_RATE
    imu_timeout_s: float = 0.5
    initial_pose: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))


class CommandVerdict(enum.Enum):
    """What happened to a twist command."""

    ACCEPTED = "accepted"
    REJECTED_NON_FINITE = "not finite"
    REJECTED_ABSURD = "absurdly large"


@dataclass(frozen=True)
class WheelCommand:
    """Wheel speeds to send now.

    Attributes:
        wheel_speeds_rad_s: FL, FR, RL, RR, rad/s, always finite and within the limits.
        stamp_s: Time of the state this command answers (the command's stamp), s.
        timed_out: True when these are zeros because the commands stopped.
    """

    wheel_speeds_rad_s: FloatArray
    stamp_s: float
    timed_out: bool


class DriveCore:
    """Holds the last valid command and turns it into wheel speeds."""

    def __init__(self, config: DriveConfig) -> None:
        self.config = config
        self._wheels = np.zeros(4)
        self._received_s: float | None = None
        self._stamp_s = 0.0
        self.rejected_count = 0

    def on_twist(
        self, twist: ArrayLike, *, now_s: float, stamp_s: float | None = None
    ) -> CommandVerdict:
        """Take a new body twist command.

        Args:
            twist: ``(vx, vy, wz)`` in m/s, m/s, rad/s.
            now_s: Receiving clock time, s (starts the time-out).
            stamp_s: Time of the state the command answers, if the command carried one.

        Returns:
            Whether the command was taken; a refused command leaves the previous one in force
            until its time-out.
        """
        t = np.asarray(twist, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(t)):
            self.rejected_count += 1
            return CommandVerdict.REJECTED_NON_FINITE
        if np.max(np.abs(t)) > self.config.max_abs_component:
            self.rejected_count += 1
            return CommandVerdict.REJECTED_ABSURD
        c = self.config
        limited = c.geometry.limit_twist(
            t,
            max_wheel_speed=c.max_wheel_speed_rad_s,
            max_linear_speed=c.max_linear_speed_m_s,
            max_angular_speed=c.max_angular_speed_rad_s,
        )
        wheels = c.geometry.wheel_speeds_from_twist(limited)
        # Rounding in the scale can leave a wheel a few ulps over the limit; the scale has already
        # kept the direction, so this clip only removes those ulps.
        self._wheels = np.clip(wheels, -c.max_wheel_speed_rad_s, c.max_wheel_speed_rad_s)
        self._received_s = now_s
        self._stamp_s = now_s if stamp_s is None else stamp_s
        return CommandVerdict.ACCEPTED

    def command(self, now_s: float) -> WheelCommand:
        """The wheel command in force at ``now_s``: the last valid one, or zeros after a time-out.

        A clock that went backwards (a simulation reset) also gives zeros.
        """
        received = self._received_s
        if received is None or not (0.0 <= now_s - received <= self.config.cmd_timeout_s):
            return WheelCommand(np.zeros(4), now_s, timed_out=True)
        return WheelCommand(self._wheels.copy(), self._stamp_s, timed_out=False)


# The mecanum_drive node's parameters; the node declares exactly these (see ros_params).
JOINT_NAMES_DEFAULT = ["wheel_fl_joint", "wheel_fr_joint", "wheel_rl_joint", "wheel_rr_joint"]

DRIVE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("wheel_radius", 0.04, "wheel rolling radius, m", 1e-3, 1.0),
    ParamSpec("lx", 0.10, "half wheelbase (centre to front axle), m", 0.0, 5.0),
    ParamSpec("ly", 0.12, "half track (centre to wheel contact), m", 0.0, 5.0),
    ParamSpec(
        "max_wheel_speed",
        DEFAULT_ROBOT.servo.velocity_limit_rad_s,
        "largest |wheel speed| commanded, rad/s (default: XL430 velocity limit 265 x 0.229 rpm)",
        1e-3,
        1e3,
    ),
    ParamSpec(
        "max_linear_speed",
        DEFAULT_ROBOT.limits.max_linear_speed_m_s,
        "largest |(vx, vy)| commanded, m/s",
        1e-4,
        100.0,
    ),
    ParamSpec(
        "max_angular_speed",
        DEFAULT_ROBOT.limits.max_angular_speed_rad_s,
        "largest |wz| commanded, rad/s",
        1e-4,
        100.0,
    ),
    ParamSpec(
        "cmd_timeout", 0.5, "zero the wheels after this long without a command, s", 1e-3, 60.0
    ),
    ParamSpec(
        "command_rate",
        50.0,
        "rate of repeating the wheel command, Hz (0: publish only on a new command)",
        0.0,
        1000.0,
    ),
    ParamSpec("use_stamped_cmd_vel", False, "subscribe geometry_msgs/TwistStamped, not Twist"),
    ParamSpec("publish_tf", True, "broadcast odom -> base_link when tf2_ros is available"),
    ParamSpec("initial_x", 0.0, "odometry pose at start and after a reset: x, m", -1e3, 1e3),
    ParamSpec("initial_y", 0.0, "odometry pose at start and after a reset: y, m", -1e3, 1e3),
    ParamSpec("initial_yaw", 0.0, "odometry pose at start and after a reset: yaw, rad", -7.0, 7.0),
    ParamSpec("odom_frame_id", "odom", "frame of the odometry pose"),
    ParamSpec("base_frame_id", "base_link", "frame of the robot body"),
    ParamSpec("wheel_joint_names", JOINT_NAMES_DEFAULT, "joint names, order FL FR RL RR", length=4),
    ParamSpec(
        "odom_scale_x",
        1.0,
        "wheel odometry: factor on the forward increment (mecanum-bringup calibrate)",
        0.5,
        1.5,
    ),
    ParamSpec("odom_scale_y", 1.0, "wheel odometry: factor on the sideways increment", 0.5, 1.5),
    ParamSpec(
        "odom_scale_yaw", 1.0, "wheel odometry: factor on the wheels' heading increment", 0.5, 1.5
    ),
    ParamSpec("use_imu_heading", False, "odometry heading from the IMU's z gyro (imu_topic)"),
    ParamSpec("imu_topic", "imu", "sensor_msgs/Imu topic for use_imu_heading"),
    ParamSpec(
        "imu_heading",
        ImuHeading.GYRO_RATE.value,
        "use_imu_heading: heading changes from the gyro rate or the IMU's own orientation",
        choices=tuple(h.value for h in ImuHeading),
    ),
    ParamSpec(
        "imu_timeout",
        0.5,
        "use_imu_heading: wall seconds to wait for the gyro before using the wheels' heading",
        1e-3,
        10.0,
    ),
)


def drive_config_from_params(values: Mapping[str, ParamValue]) -> DriveConfig:
    """Build the drive's config from validated parameter values (see :data:`DRIVE_PARAMS`).

    Raises:
        GeometryError: The geometry values do not describe a robot (e.g. lx + ly = 0).
    """

    def number(name: str) -> float:
        value = values[name]
        assert isinstance(value, (int, float))  # guaranteed by validate_value
        return float(value)

    geometry = MecanumGeometry(number("wheel_radius"), number("lx"), number("ly"))
    return DriveConfig(
        geometry=geometry,
        max_wheel_speed_rad_s=number("max_wheel_speed"),
        max_linear_speed_m_s=number("max_linear_speed"),
        max_angular_speed_rad_s=number("max_angular_speed"),
        cmd_timeout_s=number("cmd_timeout"),
        odometry_calibration=OdometryCalibration(
            number("odom_scale_x"), number("odom_scale_y"), number("odom_scale_yaw")
        ),
        use_imu_heading=bool(values["use_imu_heading"]),
        imu_heading=ImuHeading(str(values["imu_heading"])),
        imu_timeout_s=number("imu_timeout"),
        initial_pose=Pose2D(number("initial_x"), number("initial_y"), number("initial_yaw")),
    )
