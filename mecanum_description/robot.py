"""The robot YAML (``config/robot.yaml``) read and validated into frozen dataclasses.

This is the single source of every robot number: geometry, servo, speed and acceleration limits.
Modules elsewhere read them from here (:data:`DEFAULT_ROBOT` for defaults) and hard-code none.

Pure: PyYAML only. The xacro reads the same file, so these values and the URDF always agree;
:func:`load_robot_config` checks the file first so that a bad value gives one clear error naming
the field and the file instead of a broken model further down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mecanum_description.errors import RobotConfigError
from mecanum_description.realism import RealismProfile, realism_section
from mecanum_description.yaml_file import load_yaml

PACKAGE_DIR = Path(__file__).resolve().parent
DEFAULT_ROBOT_CONFIG = PACKAGE_DIR / "config" / "robot.yaml"
"""The default robot's YAML."""
DEFAULT_XACRO = PACKAGE_DIR / "urdf" / "mecanum.urdf.xacro"
"""The robot description; its ``config_file`` argument names the YAML (default: the above)."""


@dataclass(frozen=True)
class ChassisConfig:
    """Chassis: wheel placement, plates and mass (m, kg)."""

    lx_m: float
    ly_m: float
    plate_length_m: float
    plate_width_m: float
    plate_thickness_m: float
    plate_gap_m: float
    mass_kg: float


@dataclass(frozen=True)
class WheelConfig:
    """Wheel hub: rolling radius, width, mass (m, kg)."""

    radius_m: float
    width_m: float
    hub_mass_kg: float


@dataclass(frozen=True)
class RollerConfig:
    """Passive rollers of one wheel."""

    count: int
    radius_m: float
    mass_kg: float


@dataclass(frozen=True)
class ImuConfig:
    """IMU mounting: position of ``imu_link`` in ``base_link``, m, shape (3,)."""

    xyz_m: tuple[float, float, float]


@dataclass(frozen=True)
class ServoConfig:
    """Wheel servo in velocity mode (N.m, rad/s, kg m^2)."""

    model: str
    stall_torque_nm: float
    no_load_speed_rad_s: float
    velocity_limit_rad_s: float
    velocity_gain_per_rad_s: float
    hold_stiffness_nm_per_rad: float
    hold_torque_nm: float
    reflected_inertia_kg_m2: float


@dataclass(frozen=True)
class LimitsConfig:
    """What the controllers may command (m/s, rad/s, rad/s^2).

    ``max_wheel_speed_rad_s`` is not here: it is the servo's ``velocity_limit_rad_s``.
    """

    max_linear_speed_m_s: float
    max_angular_speed_rad_s: float
    max_wheel_acceleration_rad_s2: float


@dataclass(frozen=True)
class SimulationConfig:
    """MuJoCo settings for this robot."""

    timestep_s: float
    friction: float
    roller_damping_nm_s: float
    roller_armature_kg_m2: float
    solver_iterations: int
    cone: str


@dataclass(frozen=True)
class OdometryConfig:
    """Calibration of the wheel odometry (optional ``odometry:`` section; default 1.0 each).

    Factors of true motion over wheel-odometry motion per body axis, as measured by
    ``mecanum-bringup calibrate`` (simulation) or by measured runs (see ``docs/odometry.md``),
    and each wheel's effective radius over ``wheel.radius_m`` (``wheel_radius_scale``, FL FR RL
    RR, as ``mecanum-bringup identify --write`` stores it), which the drive uses for its wheel
    commands and its odometry. What the controllers believe: the simulated robot's wheels are
    built from ``wheel.radius_m`` alone.
    """

    scale_x: float = 1.0
    scale_y: float = 1.0
    scale_yaw: float = 1.0
    wheel_radius_scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)


@dataclass(frozen=True)
class EstimationConfig:
    """Noise model of the odometry and the wheel + IMU filter (optional ``estimation:`` section).

    The defaults are the packaged robot.yaml's numbers; the YAML gives each one's source.

    Attributes:
        encoder_ticks_per_rev: Resolution of a wheel's present position.
        slip_fraction: Std of the roller slip velocity per unit of wheel surface speed, per axis
            (x, y, yaw; the yaw's as a velocity at the lever ``lx + ly``).
        slip_per_accel_s: Extra std of the slip velocity per m/s^2 of acceleration, per axis, s.
        slip_correlation_s: How long a slip persists (its errors do not average out faster),
            per axis, s.
        scale_std: Std of the per-axis odometry scale errors of a robot as built (x, y, yaw).
        heading_coupling_std_rad_m: Std of the heading the wheels count per metre of forward
            and of sideways travel on a robot as built (wheels of unequal radius), rad/m.
        accel_std_m_s2: Std of the robot's linear acceleration (how fast vx, vy change), m/s^2.
        angular_accel_std_rad_s2: Std of the angular acceleration, rad/s^2.
        standstill_std: Std of ``(vx, vy, wz)`` while no encoder moves (m/s, m/s, rad/s).
        gyro_noise_density_rad_s_sqrt_hz: Gyro white noise density, rad/s/sqrt(Hz).
        gyro_quantization_rad_s: Gyro output step (range / 2^15), rad/s.
        gyro_bias_std_rad_s: Std of the gyro bias left after the start-up calibration, rad/s.
        gyro_bias_walk_rad_s_sqrt_s: Bias random walk, rad/s/sqrt(s).
        gyro_scale_std: Std of the gyro's sensitivity error (a fraction).
        gyro_deadband_rad_s: The firmware reports a rate at most this large as 0, rad/s.
        gyro_bandwidth_hz: Noise bandwidth of one reported rate sample, Hz.
        gyro_rate_alias_std_rad_s: Std of a reported sample's true rate about the mean rate of
            the state interval it stands for (the chassis' rate wobble the sampling aliases),
            rad/s.
    """

    encoder_ticks_per_rev: int = 4096
    slip_fraction: tuple[float, float, float] = (0.0134, 0.0147, 0.0029)
    slip_per_accel_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    slip_correlation_s: tuple[float, float, float] = (0.5, 0.5, 2.0)
    scale_std: tuple[float, float, float] = (0.0062, 0.0165, 0.0079)
    heading_coupling_std_rad_m: tuple[float, float] = (0.0131, 0.0132)
    accel_std_m_s2: float = 1.0
    angular_accel_std_rad_s2: float = 4.5
    standstill_std: tuple[float, float, float] = (1e-4, 1e-4, 1e-4)
    gyro_noise_density_rad_s_sqrt_hz: float = 2.618e-4
    gyro_quantization_rad_s: float = 1.0642e-3
    gyro_bias_std_rad_s: float = 1.07e-3
    gyro_bias_walk_rad_s_sqrt_s: float = 5.24e-6
    gyro_scale_std: float = 0.005
    gyro_deadband_rad_s: float = 3.2e-3
    gyro_bandwidth_hz: float = 27.0
    gyro_rate_alias_std_rad_s: float = 3.74e-3


@dataclass(frozen=True)
class RobotConfig:
    """The whole robot YAML.

    Attributes:
        name: Robot name (the URDF's robot name).
        chassis: Wheel placement, plates, mass.
        wheel: Hub radius, width and mass.
        rollers: Roller count, radius, mass.
        imu: IMU position.
        servo: Wheel servo limits and loop.
        limits: Speed and acceleration limits for the controllers.
        simulation: MuJoCo settings.
        path: The file this was read from.
        odometry: Wheel odometry calibration (1.0 each without the section).
        estimation: Noise model of the odometry and the fusion filter.
        realism: The realistic simulation profile (``realism:``; the defaults without it).
    """

    name: str
    chassis: ChassisConfig
    wheel: WheelConfig
    rollers: RollerConfig
    imu: ImuConfig
    servo: ServoConfig
    limits: LimitsConfig
    simulation: SimulationConfig
    path: Path
    odometry: OdometryConfig = field(default_factory=OdometryConfig)
    estimation: EstimationConfig = field(default_factory=EstimationConfig)
    realism: RealismProfile = field(default_factory=RealismProfile)


class _Reader:
    """Typed access to one mapping of the YAML, with errors that name the field and file."""

    def __init__(self, data: object, section: str, path: Path) -> None:
        self.section = section
        self.path = path
        if not isinstance(data, dict):
            raise self.error(section, f"must be a mapping, got {data!r}")
        self.data: dict[str, Any] = data

    def error(self, field: str, why: str) -> RobotConfigError:
        return RobotConfigError(f"{self.path}: field '{field}' {why}")

    def _get(self, key: str) -> object:
        field = f"{self.section}.{key}" if self.section else key
        if key not in self.data:
            raise self.error(field, "is missing")
        return self.data[key]

    def number(self, key: str, low: float, high: float) -> float:
        value = self._get(key)
        field = f"{self.section}.{key}"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(field, f"must be a number, got {value!r}")
        if not (math.isfinite(value) and low <= value <= high):
            raise self.error(field, f"= {value!r} is outside [{low:g}, {high:g}]")
        return float(value)

    def integer(self, key: str, low: int, high: int) -> int:
        value = self._get(key)
        field = f"{self.section}.{key}"
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise self.error(field, f"must be an integer in [{low}, {high}], got {value!r}")
        return value

    def text(self, key: str, choices: tuple[str, ...] | None = None) -> str:
        value = self._get(key)
        field = f"{self.section}.{key}" if self.section else key
        if not isinstance(value, str) or not value:
            raise self.error(field, f"must be a non-empty string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.error(field, f"= {value!r} is not one of {', '.join(choices)}")
        return value

    def vector3(self, key: str, bound: float) -> tuple[float, float, float]:
        why = f"must be 3 finite numbers within +-{bound:g}"
        x, y, z = self._numbers(key, 3, -bound, bound, why)
        return (x, y, z)

    def per_axis(self, key: str, low: float, high: float) -> tuple[float, float, float]:
        """One number for the three axes (x, y, yaw), or a list of three."""
        if not isinstance(self._get(key), list):
            value = self.number(key, low, high)
            return (value, value, value)
        why = f"must be one number or 3 numbers (x, y, yaw) in [{low:g}, {high:g}]"
        x, y, z = self._numbers(key, 3, low, high, why)
        return (x, y, z)

    def pair(self, key: str, low: float, high: float) -> tuple[float, float]:
        why = f"must be 2 numbers (x, y) in [{low:g}, {high:g}]"
        x, y = self._numbers(key, 2, low, high, why)
        return (x, y)

    def factors4(self, key: str, low: float, high: float) -> tuple[float, float, float, float]:
        why = f"must be 4 numbers in [{low:g}, {high:g}] (FL FR RL RR)"
        fl, fr, rl, rr = self._numbers(key, 4, low, high, why)
        return (fl, fr, rl, rr)

    def _numbers(self, key: str, count: int, low: float, high: float, why: str) -> list[float]:
        """A list of ``count`` finite numbers in ``[low, high]``, else the error ``why``."""
        value = self._get(key)
        items: list[object] = list(value) if isinstance(value, list) else []
        numbers = [
            float(v) for v in items if isinstance(v, (int, float)) and not isinstance(v, bool)
        ]
        if (
            len(items) != count
            or len(numbers) != count
            or not all(math.isfinite(v) and low <= v <= high for v in numbers)
        ):
            raise self.error(f"{self.section}.{key}", f"{why}, got {value!r}")
        return numbers

    def section_reader(self, key: str) -> _Reader:
        return _Reader(self._get(key), key, self.path)


def load_robot_config(path: str | Path | None = None) -> RobotConfig:
    """Read and validate a robot YAML.

    Args:
        path: The YAML file; default :data:`DEFAULT_ROBOT_CONFIG`.

    Returns:
        The validated configuration.

    Raises:
        RobotConfigError: The file cannot be read or parsed, or a field is missing, of the wrong
            type or out of range; the message names the file and the field.
    """
    file = Path(path) if path is not None else DEFAULT_ROBOT_CONFIG
    data = load_yaml(file, "robot config", RobotConfigError)
    root = _Reader(data, "", file)
    c = root.section_reader("chassis")
    chassis = ChassisConfig(
        lx_m=c.number("lx_m", 0.0, 5.0),
        ly_m=c.number("ly_m", 0.0, 5.0),
        plate_length_m=c.number("plate_length_m", 1e-3, 10.0),
        plate_width_m=c.number("plate_width_m", 1e-3, 10.0),
        plate_thickness_m=c.number("plate_thickness_m", 1e-4, 1.0),
        plate_gap_m=c.number("plate_gap_m", 0.0, 2.0),
        mass_kg=c.number("mass_kg", 1e-3, 1e3),
    )
    if chassis.lx_m + chassis.ly_m <= 0.0:
        raise c.error("chassis.lx_m + chassis.ly_m", "must be > 0")
    w = root.section_reader("wheel")
    wheel = WheelConfig(
        radius_m=w.number("radius_m", 1e-3, 1.0),
        width_m=w.number("width_m", 1e-3, 1.0),
        hub_mass_kg=w.number("hub_mass_kg", 1e-4, 100.0),
    )
    r = root.section_reader("rollers")
    rollers = RollerConfig(
        count=r.integer("count", 4, 64),
        radius_m=r.number("radius_m", 1e-4, 1.0),
        mass_kg=r.number("mass_kg", 1e-5, 10.0),
    )
    if rollers.radius_m >= wheel.radius_m:
        raise r.error("rollers.radius_m", f"must be below wheel.radius_m = {wheel.radius_m:g}")
    if chassis.plate_width_m / 2.0 >= chassis.ly_m - wheel.width_m / 2.0:
        raise c.error("chassis.plate_width_m", "is so wide that the plates overlap the wheels")
    i = root.section_reader("imu")
    imu = ImuConfig(xyz_m=i.vector3("xyz_m", 10.0))
    s = root.section_reader("servo")
    servo = ServoConfig(
        model=s.text("model"),
        stall_torque_nm=s.number("stall_torque_nm", 1e-3, 1e3),
        no_load_speed_rad_s=s.number("no_load_speed_rad_s", 1e-2, 1e3),
        velocity_limit_rad_s=s.number("velocity_limit_rad_s", 1e-2, 1e3),
        velocity_gain_per_rad_s=s.number("velocity_gain_per_rad_s", 1e-3, 1e3),
        hold_stiffness_nm_per_rad=s.number("hold_stiffness_nm_per_rad", 1e-6, 1e4),
        hold_torque_nm=s.number("hold_torque_nm", 0.0, 1e3),
        reflected_inertia_kg_m2=s.number("reflected_inertia_kg_m2", 0.0, 10.0),
    )
    if servo.hold_torque_nm >= servo.stall_torque_nm:
        raise s.error("servo.hold_torque_nm", "must be below servo.stall_torque_nm")
    lim = root.section_reader("limits")
    limits = LimitsConfig(
        max_linear_speed_m_s=lim.number("max_linear_speed_m_s", 1e-4, 100.0),
        max_angular_speed_rad_s=lim.number("max_angular_speed_rad_s", 1e-4, 100.0),
        max_wheel_acceleration_rad_s2=lim.number("max_wheel_acceleration_rad_s2", 1e-2, 1e5),
    )
    m = root.section_reader("simulation")
    simulation = SimulationConfig(
        timestep_s=m.number("timestep_s", 1e-5, 0.02),
        friction=m.number("friction", 1e-3, 10.0),
        roller_damping_nm_s=m.number("roller_damping_nm_s", 0.0, 1.0),
        roller_armature_kg_m2=m.number("roller_armature_kg_m2", 0.0, 1.0),
        solver_iterations=m.integer("solver_iterations", 1, 1000),
        cone=m.text("cone", ("pyramidal", "elliptic")),
    )
    odometry = OdometryConfig()
    if "odometry" in root.data:
        o = root.section_reader("odometry")
        odometry = OdometryConfig(
            scale_x=o.number("scale_x", 0.5, 1.5),
            scale_y=o.number("scale_y", 0.5, 1.5),
            scale_yaw=o.number("scale_yaw", 0.5, 1.5),
            wheel_radius_scale=(
                o.factors4("wheel_radius_scale", 0.9, 1.1)
                if "wheel_radius_scale" in o.data
                else (1.0, 1.0, 1.0, 1.0)
            ),
        )
    estimation = EstimationConfig()
    if "estimation" in root.data:
        e = root.section_reader("estimation")
        scale = e.vector3("scale_std", 0.5)
        standstill = e.vector3("standstill_std", 1.0)
        for key, values in (("scale_std", scale), ("standstill_std", standstill)):
            if min(values) <= 0.0:
                raise e.error(f"estimation.{key}", f"must be > 0, got {list(values)}")
        estimation = EstimationConfig(
            encoder_ticks_per_rev=e.integer("encoder_ticks_per_rev", 4, 1 << 24),
            slip_fraction=e.per_axis("slip_fraction", 0.0, 1.0),
            slip_per_accel_s=e.per_axis("slip_per_accel_s", 0.0, 10.0),
            slip_correlation_s=e.per_axis("slip_correlation_s", 1e-3, 100.0),
            scale_std=scale,
            heading_coupling_std_rad_m=(
                e.pair("heading_coupling_std_rad_m", 0.0, 1.0)
                if "heading_coupling_std_rad_m" in e.data
                else (0.0, 0.0)  # an older robot file: no coupling
            ),
            accel_std_m_s2=e.number("accel_std_m_s2", 1e-3, 100.0),
            angular_accel_std_rad_s2=e.number("angular_accel_std_rad_s2", 1e-3, 1000.0),
            standstill_std=standstill,
            gyro_noise_density_rad_s_sqrt_hz=e.number(
                "gyro_noise_density_rad_s_sqrt_hz", 1e-7, 1.0
            ),
            gyro_quantization_rad_s=e.number("gyro_quantization_rad_s", 0.0, 1.0),
            gyro_bias_std_rad_s=e.number("gyro_bias_std_rad_s", 1e-7, 1.0),
            gyro_bias_walk_rad_s_sqrt_s=e.number("gyro_bias_walk_rad_s_sqrt_s", 0.0, 1.0),
            gyro_scale_std=e.number("gyro_scale_std", 1e-6, 0.5),
            gyro_deadband_rad_s=e.number("gyro_deadband_rad_s", 0.0, 1.0),
            gyro_bandwidth_hz=e.number("gyro_bandwidth_hz", 0.1, 1e4),
            gyro_rate_alias_std_rad_s=(
                e.number("gyro_rate_alias_std_rad_s", 0.0, 1.0)
                if "gyro_rate_alias_std_rad_s" in e.data
                else 0.0  # an older robot file: no alias
            ),
        )
    return RobotConfig(
        name=root.text("name"),
        chassis=chassis,
        wheel=wheel,
        rollers=rollers,
        imu=imu,
        servo=servo,
        limits=limits,
        simulation=simulation,
        path=file,
        odometry=odometry,
        estimation=estimation,
        realism=realism_section(data, file),
    )


def load_realism_profile(config_file: str | Path | None) -> RealismProfile:
    """The ``realism:`` section of a robot YAML (default: the default robot's).

    Raises:
        RobotConfigError: The file cannot be read or has a bad field (``RealismError`` for the
            ``realism:`` section).
    """
    return load_robot_config(config_file).realism


DEFAULT_ROBOT: RobotConfig = load_robot_config()
"""The packaged default robot, read once at import; the source of every default limit."""
