"""The realistic profile: the robot's sensors, link and build tolerances, and seeded draws.

Pure: numpy and PyYAML. A :class:`RealismProfile` (frozen, read from the ``realism:`` section of the
robot YAML, every number with its source there) says how the real robot differs from the ideal
simulation; :func:`draw_plant` turns a profile and a seed into one robot *as built*
(:class:`PlantDraw`: per-wheel radius, lx/ly, mass and centre of mass, friction, gyro bias and
scale, servo lag, link latency). The runtime models are small seeded objects the simulator's
stepper calls once per state cycle:

- :class:`ImuModel`: the OpenCR's IMU as its firmware reports it (white noise at the data sheet's
  density, residual bias after the start-up calibration plus a bias random walk, 16-bit
  quantisation at +-2000 deg/s, the firmware's +-3 LSB dead band and its LSB factor, yaw
  integrated from the reported rates);
- :func:`quantize_servo_state` / :func:`quantize_goal_velocity`: the XL430 registers (4096
  ticks/rev, 0.229 rpm);
- :class:`LinkModel`: per-cycle command latency with jitter and an occasional missed cycle.

Everything is a deterministic function of ``(profile, seed)``: the same seed gives the same robot
and the same noise. The ideal profile is ``None`` everywhere (no model runs at all).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_description.errors import RobotConfigError

FloatArray = NDArray[np.float64]

DEG = math.pi / 180.0
RPM = 2.0 * math.pi / 60.0
G0_M_S2 = 9.80665


class Realism(Enum):
    """Simulation fidelity: ``ideal`` (exact sensors, no link, nominal robot) or ``realistic``."""

    IDEAL = "ideal"
    REALISTIC = "realistic"


class RealismError(RobotConfigError):
    """A bad ``realism:`` section or argument; the message names the field."""


# --- the profile ---------------------------------------------------------------------------


@dataclass(frozen=True)
class ImuProfile:
    """The OpenCR IMU as its firmware reports it (see robot.yaml ``realism.imu`` for sources).

    Attributes:
        gyro_noise_density_deg_s_rt_hz: Rate noise spectral density, deg/s/sqrt(Hz).
        gyro_bandwidth_hz: Noise bandwidth of the reported rate (DLPF and moving average), Hz.
        gyro_range_deg_s: Full scale, deg/s (16-bit signed over +-range).
        gyro_reported_rad_s_per_lsb: The firmware's conversion factor, rad/s per LSB.
        gyro_deadband_lsb: The firmware zeroes rates of at most this many LSB.
        gyro_residual_bias_std_deg_s: Bias left after the start-up calibration (std), deg/s.
        gyro_bias_random_walk_deg_s_rt_s: Bias random walk, deg/s/sqrt(s).
        gyro_scale_std: Sensitivity error of the gyro (std, fraction).
        accel_noise_density_ug_rt_hz: Accelerometer noise density, micro-g/sqrt(Hz).
        accel_bandwidth_hz: Accelerometer noise bandwidth, Hz.
        accel_range_g: Accelerometer full scale, g (16-bit signed).
    """

    gyro_noise_density_deg_s_rt_hz: float = 0.015
    gyro_bandwidth_hz: float = 27.0
    gyro_range_deg_s: float = 2000.0
    gyro_reported_rad_s_per_lsb: float = 0.0010642
    gyro_deadband_lsb: int = 3
    gyro_residual_bias_std_deg_s: float = 0.05
    gyro_bias_random_walk_deg_s_rt_s: float = 0.0003
    gyro_scale_std: float = 0.005
    accel_noise_density_ug_rt_hz: float = 230.0
    accel_bandwidth_hz: float = 50.0
    accel_range_g: float = 2.0

    @property
    def gyro_lsb_rad_s(self) -> float:
        """One LSB of the raw gyro register, rad/s."""
        return self.gyro_range_deg_s * DEG / 32768.0

    @property
    def gyro_noise_std_rad_s(self) -> float:
        """White noise of one reported sample, rad/s."""
        return self.gyro_noise_density_deg_s_rt_hz * DEG * math.sqrt(self.gyro_bandwidth_hz)

    @property
    def accel_lsb_m_s2(self) -> float:
        """One LSB of the raw accelerometer register, m/s^2."""
        return self.accel_range_g * G0_M_S2 / 32768.0

    @property
    def accel_noise_std_m_s2(self) -> float:
        """White noise of one accelerometer sample, m/s^2."""
        return (
            self.accel_noise_density_ug_rt_hz * 1e-6 * G0_M_S2 * math.sqrt(self.accel_bandwidth_hz)
        )


@dataclass(frozen=True)
class ServoProfile:
    """XL430 registers and velocity response.

    Attributes:
        position_ticks_per_rev: Present Position resolution, ticks per revolution.
        velocity_unit_rpm: Present/Goal Velocity register unit, rpm.
        time_constant_s: Nominal first-order lag of the servo's velocity loop, s.
        time_constant_tolerance: Relative spread of that lag between servos (uniform +-).
    """

    position_ticks_per_rev: int = 4096
    velocity_unit_rpm: float = 0.229
    time_constant_s: float = 0.02
    time_constant_tolerance: float = 0.2

    @property
    def position_unit_rad(self) -> float:
        """One position tick, rad."""
        return 2.0 * math.pi / self.position_ticks_per_rev

    @property
    def velocity_unit_rad_s(self) -> float:
        """One velocity register unit, rad/s."""
        return self.velocity_unit_rpm * RPM


@dataclass(frozen=True)
class LinkProfile:
    """Pi - OpenCR - servo chain timing.

    Attributes:
        command_latency_s: Fixed part of the command-to-servo delay, s.
        command_jitter_s: Extra uniform delay in [0, jitter], drawn per cycle, s.
        command_latency_tolerance_s: Robot-to-robot spread of the fixed part (uniform +-), s.
        state_latency_s: Age of the servo state when the host publishes it, s.
        missed_cycle_probability: Chance per cycle that the command and the state are lost.
    """

    command_latency_s: float = 0.004
    command_jitter_s: float = 0.004
    command_latency_tolerance_s: float = 0.002
    state_latency_s: float = 0.002
    missed_cycle_probability: float = 0.002


@dataclass(frozen=True)
class Tolerances:
    """How far a robot as built may be from the nominal one (uniform +- unless stated).

    Attributes:
        wheel_radius_rel: Per-wheel effective rolling radius, fraction.
        lx_m: Half wheelbase, m.
        ly_m: Half track, m.
        mass_rel: Chassis mass, fraction.
        com_offset_m: Centre-of-mass offset in x and y, m.
        friction_rel: Roller-floor friction, fraction.
        roller_damping_rel: Roller bearing damping, fraction.
    """

    wheel_radius_rel: float = 0.01
    lx_m: float = 0.002
    ly_m: float = 0.002
    mass_rel: float = 0.1
    com_offset_m: float = 0.01
    friction_rel: float = 0.2
    roller_damping_rel: float = 0.5


@dataclass(frozen=True)
class RealismProfile:
    """Everything the realistic simulation adds to the ideal one."""

    imu: ImuProfile = field(default_factory=ImuProfile)
    servo: ServoProfile = field(default_factory=ServoProfile)
    link: LinkProfile = field(default_factory=LinkProfile)
    tolerances: Tolerances = field(default_factory=Tolerances)


def _section(data: Mapping[str, Any], cls: type[Any], where: str) -> Any:
    """One profile section from a mapping: known keys only, numbers checked finite and >= 0."""
    if not isinstance(data, Mapping):
        msg = f"{where} must be a mapping, got {data!r}"
        raise RealismError(msg)
    defaults = cls()
    values: dict[str, Any] = {}
    for key, value in data.items():
        if not hasattr(defaults, key) or key.startswith("_"):
            msg = f"{where}.{key} is not a known field"
            raise RealismError(msg)
        default = getattr(defaults, key)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            msg = f"{where}.{key} must be a number, got {value!r}"
            raise RealismError(msg)
        if not (math.isfinite(value) and value >= 0.0):
            msg = f"{where}.{key} = {value!r} must be finite and >= 0"
            raise RealismError(msg)
        values[key] = int(value) if isinstance(default, int) else float(value)
    profile = cls(**values)
    return profile


def profile_from_mapping(
    data: Mapping[str, Any] | None, *, where: str = "realism"
) -> RealismProfile:
    """A :class:`RealismProfile` from the ``realism:`` section (missing keys: the defaults).

    Raises:
        RealismError: Unknown key, non-number or negative value; the message names the field.
    """
    if data is None:
        return RealismProfile()
    if not isinstance(data, Mapping):
        msg = f"{where} must be a mapping, got {data!r}"
        raise RealismError(msg)
    parts = {
        "imu": ImuProfile,
        "servo": ServoProfile,
        "link": LinkProfile,
        "tolerances": Tolerances,
    }
    unknown = set(data) - set(parts)
    if unknown:
        msg = f"{where}.{sorted(unknown)[0]} is not a known section ({', '.join(parts)})"
        raise RealismError(msg)
    sections = {k: _section(data.get(k) or {}, cls, f"{where}.{k}") for k, cls in parts.items()}
    profile = RealismProfile(**sections)
    if profile.link.missed_cycle_probability >= 1.0:
        msg = f"{where}.link.missed_cycle_probability must be below 1"
        raise RealismError(msg)
    if profile.servo.position_ticks_per_rev < 1:
        msg = f"{where}.servo.position_ticks_per_rev must be >= 1"
        raise RealismError(msg)
    return profile


def realism_section(data: object, path: Path) -> RealismProfile:
    """The profile of a parsed robot YAML's ``realism:`` entry (absent: the defaults).

    Raises:
        RealismError: A bad field; the message names the file and the field.
    """
    if not isinstance(data, dict) or data.get("realism") is None:
        return RealismProfile()
    try:
        return profile_from_mapping(data["realism"])
    except RealismError as err:
        msg = f"{path}: {err}"
        raise RealismError(msg) from err


# --- one robot as built --------------------------------------------------------------------


@dataclass(frozen=True)
class PlantDraw:
    """One robot as built: its deviations from the nominal description.

    Attributes:
        seed: The seed it was drawn with (None: the nominal robot with realistic sensors).
        wheel_radius_scale: Effective rolling radius over nominal, FL FR RL RR.
        lx_offset_m: Half wheelbase minus nominal, m.
        ly_offset_m: Half track minus nominal, m.
        mass_scale: Chassis mass over nominal.
        com_offset_m: Centre-of-mass offset of the chassis in x, y, m.
        friction_scale: Roller-floor friction over nominal.
        roller_damping_scale: Roller bearing damping over nominal.
        gyro_bias_rad_s: Gyro bias left after start-up calibration, x y z, rad/s.
        gyro_scale: Reported over true rate (the sensor's sensitivity error times the
            firmware's LSB factor over the true LSB).
        servo_time_constant_s: Velocity-loop lag of each servo, FL FR RL RR, s.
        command_latency_s: Fixed part of this robot's command delay, s.
    """

    seed: int | None
    wheel_radius_scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    lx_offset_m: float = 0.0
    ly_offset_m: float = 0.0
    mass_scale: float = 1.0
    com_offset_m: tuple[float, float] = (0.0, 0.0)
    friction_scale: float = 1.0
    roller_damping_scale: float = 1.0
    gyro_bias_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_scale: float = 1.0
    servo_time_constant_s: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    command_latency_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (for ``summary.json``)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @property
    def is_nominal_build(self) -> bool:
        """True when the geometry and masses are the nominal ones."""
        return (
            self.wheel_radius_scale == (1.0, 1.0, 1.0, 1.0)
            and self.lx_offset_m == 0.0
            and self.ly_offset_m == 0.0
            and self.mass_scale == 1.0
            and self.com_offset_m == (0.0, 0.0)
            and self.friction_scale == 1.0
            and self.roller_damping_scale == 1.0
        )


def _uniform(rng: np.random.Generator, half_width: float, size: int | None = None) -> Any:
    return rng.uniform(-half_width, half_width, size)


def nominal_plant(profile: RealismProfile) -> PlantDraw:
    """The nominal robot with the profile's nominal sensor and servo figures (no draw)."""
    imu = profile.imu
    return PlantDraw(
        seed=None,
        gyro_scale=imu.gyro_reported_rad_s_per_lsb / imu.gyro_lsb_rad_s,
        servo_time_constant_s=(profile.servo.time_constant_s,) * 4,
        command_latency_s=profile.link.command_latency_s,
    )


def draw_plant(profile: RealismProfile, seed: int | None) -> PlantDraw:
    """One robot as built, drawn from the profile's tolerances; ``None`` = the nominal robot.

    The draw uses its own stream (``SeedSequence([seed, 0])``), so the noise of a run
    (stream 1) never changes the robot.
    """
    if seed is None:
        return nominal_plant(profile)
    if seed < 0:
        msg = f"seed must be >= 0, got {seed}"
        raise RealismError(msg)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0]))
    t, imu, servo = profile.tolerances, profile.imu, profile.servo
    radius = 1.0 + _uniform(rng, t.wheel_radius_rel, 4)
    lx, ly = _uniform(rng, t.lx_m), _uniform(rng, t.ly_m)
    mass = 1.0 + _uniform(rng, t.mass_rel)
    com = _uniform(rng, t.com_offset_m, 2)
    friction = 1.0 + _uniform(rng, t.friction_rel)
    damping = 1.0 + _uniform(rng, t.roller_damping_rel)
    # The start-up calibration averages 512 raw samples and truncates to whole LSB (>> 9):
    # what is left is the truncation (0..1 LSB) plus the drift since (warm-up).
    truncation = rng.uniform(0.0, 1.0, 3) * imu.gyro_lsb_rad_s
    drift = rng.normal(0.0, imu.gyro_residual_bias_std_deg_s * DEG, 3)
    scale = (1.0 + rng.normal(0.0, imu.gyro_scale_std)) * (
        imu.gyro_reported_rad_s_per_lsb / imu.gyro_lsb_rad_s
    )
    tau = servo.time_constant_s * (1.0 + _uniform(rng, servo.time_constant_tolerance, 4))
    latency = profile.link.command_latency_s + _uniform(
        rng, profile.link.command_latency_tolerance_s
    )
    return PlantDraw(
        seed=seed,
        wheel_radius_scale=_t4(radius),
        lx_offset_m=float(lx),
        ly_offset_m=float(ly),
        mass_scale=float(mass),
        com_offset_m=(float(com[0]), float(com[1])),
        friction_scale=float(friction),
        roller_damping_scale=float(damping),
        gyro_bias_rad_s=_t3(truncation + drift),
        gyro_scale=float(scale),
        servo_time_constant_s=_t4(tau),
        command_latency_s=max(0.0, float(latency)),
    )


def _t4(a: ArrayLike) -> tuple[float, float, float, float]:
    v = [float(x) for x in np.asarray(a, dtype=np.float64)]
    return (v[0], v[1], v[2], v[3])


def _t3(a: ArrayLike) -> tuple[float, float, float]:
    v = [float(x) for x in np.asarray(a, dtype=np.float64)]
    return (v[0], v[1], v[2])


__all__ = [
    "ImuProfile",
    "LinkProfile",
    "PlantDraw",
    "Realism",
    "RealismError",
    "RealismProfile",
    "ServoProfile",
    "Tolerances",
    "draw_plant",
    "nominal_plant",
    "profile_from_mapping",
    "realism_section",
]
