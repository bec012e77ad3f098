"""The drive logic behind the ``mecanum_drive`` node: twist commands -> limited wheel commands.

Pure: no rclpy. The node feeds it commands and clock readings; it answers with what the wheels
must do now. A command that is not finite or is absurdly large is refused and counts as no
command at all, so the wheels never see a non-finite value; with no valid command for
``cmd_timeout_s`` the wheels are commanded to zero.

:class:`DriveConfig` is the node's parameters, declared once (:mod:`mecanum_kinematics.params`);
:func:`build_odometry` makes the odometry they select, behind one interface
(:class:`~mecanum_kinematics.estimator.OdometryEstimator`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_description import DEFAULT_ROBOT
from mecanum_description.robot import load_robot_config
from mecanum_kinematics.estimator import OdometryEstimator
from mecanum_kinematics.fusion import FusedOdometry
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.heading import GyroIntegrator, GyroWheelOdometry, ImuYawTrack
from mecanum_kinematics.noise import EstimationNoise
from mecanum_kinematics.params import NodeParams, ParamSpec, param
from mecanum_kinematics.pose import Pose2D
from mecanum_kinematics.wheel_odometry import OdometryCalibration, WheelOdometry

FloatArray = NDArray[np.float64]

JOINT_NAMES_DEFAULT = ["wheel_fl_joint", "wheel_fr_joint", "wheel_rl_joint", "wheel_rr_joint"]
"""The wheel joints, order FL FR RL RR (the URDF's names)."""


class ImuHeading(enum.Enum):
    """What of the IMU's message gives the odometry's heading changes (``imu_heading``)."""

    GYRO_RATE = "gyro_rate"
    """``angular_velocity.z`` integrated by stamps (trapezoid between messages)."""
    ORIENTATION = "orientation"
    """Change of the yaw of ``orientation``, which the IMU integrated on board at its own rate."""


class OdomSource(enum.Enum):
    """What ``/odom`` is (``odom_source``)."""

    WHEELS = "wheels"
    """Wheel odometry (its heading from the IMU with ``use_imu_heading``)."""
    FUSED = "fused"
    """The wheel + IMU Kalman filter (:mod:`mecanum_kinematics.fusion`)."""


class CommandVerdict(enum.Enum):
    """What happened to a command (a twist to ``mecanum_drive``, wheel speeds to ``mecanum_hw``)."""

    ACCEPTED = "accepted"
    STALE = "stale: stamped longer ago than cmd_timeout"
    """Taken, but too old to act on: zeros are sent until a fresh one comes."""
    REJECTED_MALFORMED = "rejected: not the expected number of values"
    REJECTED_NON_FINITE = "rejected: not finite"
    REJECTED_ABSURD = "rejected: absurdly large"


@dataclass(frozen=True)
class DriveConfig(NodeParams):
    """The drive's settings: the ``mecanum_drive`` node's parameters, declared once.

    ``DriveConfig()`` is the default robot's drive; :meth:`for_geometry` another robot's.
    """

    wheel_radius_m: float = param(
        DEFAULT_ROBOT.wheel.radius_m, "wheel rolling radius, m", 1e-3, 1.0, name="wheel_radius"
    )
    lx_m: float = param(
        DEFAULT_ROBOT.chassis.lx_m, "half wheelbase (centre to front axle), m", 0.0, 5.0, name="lx"
    )
    ly_m: float = param(
        DEFAULT_ROBOT.chassis.ly_m, "half track (centre to wheel contact), m", 0.0, 5.0, name="ly"
    )
    wheel_radius_scale: tuple[float, ...] = param(
        (1.0, 1.0, 1.0, 1.0),
        "each wheel's effective radius over wheel_radius, FL FR RL RR (mecanum-bringup identify)",
        0.9,
        1.1,
        length=4,
    )
    max_wheel_speed_rad_s: float = param(
        DEFAULT_ROBOT.servo.velocity_limit_rad_s,
        "largest |wheel speed| commanded, rad/s (default: XL430 velocity limit 265 x 0.229 rpm)",
        1e-3,
        1e3,
        name="max_wheel_speed",
    )
    max_linear_speed_m_s: float = param(
        DEFAULT_ROBOT.limits.max_linear_speed_m_s,
        "largest |(vx, vy)| commanded, m/s",
        1e-4,
        100.0,
        name="max_linear_speed",
    )
    max_angular_speed_rad_s: float = param(
        DEFAULT_ROBOT.limits.max_angular_speed_rad_s,
        "largest |wz| commanded, rad/s",
        1e-4,
        100.0,
        name="max_angular_speed",
    )
    cmd_timeout_s: float = param(
        0.5,
        "zero the wheels after this long without a command, s",
        1e-3,
        60.0,
        name="cmd_timeout",
    )
    command_rate_hz: float = param(
        50.0,
        "repeat the wheel command when no new one came for 1/rate, Hz (0: only new ones)",
        0.0,
        1000.0,
        name="command_rate",
    )
    use_stamped_cmd_vel: bool = param(False, "subscribe geometry_msgs/TwistStamped, not Twist")
    publish_tf: bool = param(True, "broadcast odom -> base_link when tf2_ros is available")
    initial_x_m: float = param(
        0.0, "odometry pose at start and after a reset: x, m", -1e3, 1e3, name="initial_x"
    )
    initial_y_m: float = param(
        0.0, "odometry pose at start and after a reset: y, m", -1e3, 1e3, name="initial_y"
    )
    initial_yaw_rad: float = param(
        0.0, "odometry pose at start and after a reset: yaw, rad", -7.0, 7.0, name="initial_yaw"
    )
    odom_frame_id: str = param("odom", "frame of the odometry pose")
    base_frame_id: str = param("base_link", "frame of the robot body")
    frame_prefix: str = param(
        "", "prefix of every frame id this node publishes (e.g. 'r1/' for a second robot)"
    )

    @property
    def odom_frame(self) -> str:
        """The odometry frame, with the frame prefix."""
        return self.frame_prefix + self.odom_frame_id

    @property
    def base_frame(self) -> str:
        """The robot body frame, with the frame prefix."""
        return self.frame_prefix + self.base_frame_id

    joint_names: tuple[str, ...] = param(
        tuple(JOINT_NAMES_DEFAULT),
        "joint names, order FL FR RL RR",
        length=4,
        name="wheel_joint_names",
    )
    odom_scale_x: float = param(
        1.0,
        "wheel odometry: factor on the forward increment (mecanum-bringup calibrate)",
        0.5,
        1.5,
    )
    odom_scale_y: float = param(1.0, "wheel odometry: factor on the sideways increment", 0.5, 1.5)
    odom_scale_yaw: float = param(
        1.0, "wheel odometry: factor on the wheels' heading increment", 0.5, 1.5
    )
    use_imu_heading: bool = param(False, "odometry heading from the IMU's z gyro (imu_topic)")
    imu_topic: str = param("imu", "sensor_msgs/Imu topic for use_imu_heading")
    imu_heading: str = param(
        ImuHeading.GYRO_RATE.value,
        "use_imu_heading: heading changes from the gyro rate or the IMU's own orientation",
        choices=tuple(h.value for h in ImuHeading),
    )
    imu_timeout_s: float = param(
        0.5,
        "use_imu_heading: wall seconds to wait for the gyro before using the wheels' heading",
        1e-3,
        10.0,
        name="imu_timeout",
    )
    odom_source: str = param(
        OdomSource.WHEELS.value,
        "what /odom is: wheel odometry, or the wheel + IMU Kalman filter (imu_topic, imu_heading, "
        "imu_timeout; noise from config_file's estimation: section)",
        choices=tuple(o.value for o in OdomSource),
    )
    config_file: str = param(
        "",
        "robot YAML whose estimation: section is /odom's noise model, for its covariance and the "
        "fusion filter (empty: mecanum_description's config/robot.yaml)",
    )
    max_abs_component: float = 1e3
    """A command component above this (in SI units) is refused as absurd (not a parameter)."""

    @classmethod
    def for_geometry(cls, geometry: MecanumGeometry, **overrides: Any) -> DriveConfig:
        """The default drive for another robot's geometry (other fields by keyword)."""
        return replace(
            cls(),
            wheel_radius_m=geometry.wheel_radius,
            lx_m=geometry.lx,
            ly_m=geometry.ly,
            wheel_radius_scale=geometry.wheel_radius_scale,
            **overrides,
        )

    @cached_property
    def geometry(self) -> MecanumGeometry:
        """Wheel radius and spacing.

        Raises:
            GeometryError: The values do not describe a robot (e.g. lx + ly = 0).
        """
        fl, fr, rl, rr = self.wheel_radius_scale
        return MecanumGeometry(self.wheel_radius_m, self.lx_m, self.ly_m, (fl, fr, rl, rr))

    @property
    def odometry_calibration(self) -> OdometryCalibration:
        """Per-axis factors of the wheel odometry."""
        return OdometryCalibration(self.odom_scale_x, self.odom_scale_y, self.odom_scale_yaw)

    @property
    def initial_pose(self) -> Pose2D:
        """Pose of the odometry at start and after a reset, m and rad."""
        return Pose2D(self.initial_x_m, self.initial_y_m, self.initial_yaw_rad)

    @property
    def imu_heading_mode(self) -> ImuHeading:
        """Which part of the IMU's message gives the heading."""
        return ImuHeading(self.imu_heading)

    @property
    def odom_source_mode(self) -> OdomSource:
        """What ``/odom`` is."""
        return OdomSource(self.odom_source)


DRIVE_PARAMS: tuple[ParamSpec, ...] = DriveConfig.specs()
"""The ``mecanum_drive`` node's parameters (derived from :class:`DriveConfig`)."""


def build_odometry(config: DriveConfig) -> OdometryEstimator:
    """The odometry the drive's parameters select, reset to the initial pose.

    Raises:
        GeometryError: The geometry values do not describe a robot.
        RobotConfigError: ``config_file`` cannot be read or is not a valid robot YAML.
    """
    orientation = config.imu_heading_mode is ImuHeading.ORIENTATION
    robot = load_robot_config(config.config_file) if config.config_file else DEFAULT_ROBOT
    noise = EstimationNoise.from_config(robot.estimation)
    if config.odom_source_mode is OdomSource.FUSED:
        fused = FusedOdometry(
            config.geometry,
            imu_timeout_s=config.imu_timeout_s,
            noise=noise,
            calibration=config.odometry_calibration,
            max_wheel_speed=config.max_wheel_speed_rad_s,
            use_orientation=orientation,
        )
        fused.reset(config.initial_pose)
        return fused
    wheels = WheelOdometry(
        config.geometry,
        max_wheel_speed=config.max_wheel_speed_rad_s,
        noise=noise.wheels,
        calibration=config.odometry_calibration,
        imu_noise=noise.imu,
    )
    odometry: OdometryEstimator = wheels
    if config.use_imu_heading:
        track = ImuYawTrack() if orientation else GyroIntegrator()
        odometry = GyroWheelOdometry(wheels, gyro_timeout_s=config.imu_timeout_s, track=track)
    odometry.reset(config.initial_pose)
    return odometry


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
    """Holds the last valid command and turns it into wheel speeds.

    One command at a time, in plain floats: numpy's per-call overhead on 3- and 4-element
    vectors would cost more than the arithmetic (the drive runs at the control rate).
    """

    def __init__(self, config: DriveConfig) -> None:
        self.config = config
        self._wheels_rad_s: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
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
        c = self.config
        values = _three_floats(twist)
        if values is None:
            self.rejected_count += 1
            return CommandVerdict.REJECTED_MALFORMED
        vx, vy, wz = values
        if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(wz)):
            self.rejected_count += 1
            return CommandVerdict.REJECTED_NON_FINITE
        if max(abs(vx), abs(vy), abs(wz)) > c.max_abs_component:
            self.rejected_count += 1
            return CommandVerdict.REJECTED_ABSURD
        scale = c.geometry.limit_scale_of(
            vx,
            vy,
            wz,
            max_wheel_speed=c.max_wheel_speed_rad_s,
            max_linear_speed=c.max_linear_speed_m_s,
            max_angular_speed=c.max_angular_speed_rad_s,
        )
        if scale < 1.0:
            vx, vy, wz = vx * scale, vy * scale, wz * scale
        # Rounding in the scale can leave a wheel a few ulps over the limit; the scale has already
        # kept the direction, so this clip only removes those ulps.
        limit = c.max_wheel_speed_rad_s
        self._wheels_rad_s = tuple(
            min(max(w, -limit), limit) for w in c.geometry.wheel_speeds_of(vx, vy, wz)
        )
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
        return WheelCommand(np.array(self._wheels_rad_s), self._stamp_s, timed_out=False)


_NUMBER = (float, int)


def _three_floats(values: ArrayLike) -> tuple[float, float, float] | None:
    """Three numbers as floats (any shape that flattens to three); None if not three."""
    if isinstance(values, tuple) and len(values) == 3:
        x, y, z = values
        if isinstance(x, _NUMBER) and isinstance(y, _NUMBER) and isinstance(z, _NUMBER):
            return float(x), float(y), float(z)
    flat = np.asarray(values, dtype=np.float64).reshape(-1)
    if flat.shape != (3,):
        return None
    x, y, z = flat.tolist()
    return x, y, z
