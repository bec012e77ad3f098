"""The realistic profile's runtime models: IMU, servo registers, link timing (seeded).

Pure: numpy only. The profile and the robot-as-built draw live in
:mod:`mecanum_description.realism` (re-exported here); these small stateful objects are what
the simulator's :class:`~mecanum_sim.realistic.RealisticChain` calls once per state cycle:

- :class:`ImuModel`: the OpenCR's IMU as its firmware reports it (white noise at the data sheet's
  density, residual bias after the start-up calibration plus a bias random walk, 16-bit
  quantisation at +-2000 deg/s, the firmware's +-3 LSB dead band and its LSB factor, yaw
  integrated from the reported rates);
- :func:`quantize_servo_state` / :func:`quantize_goal_velocity`: the XL430 registers (4096
  ticks/rev, 0.229 rpm);
- :class:`LinkModel`: per-cycle command latency with jitter and an occasional missed cycle;
- :class:`ServoLag`: each servo's velocity-loop lag.

The noise comes from :func:`noise_rng` (stream 1 of the seed; the robot's draw is stream 0), so
a run is a deterministic function of ``(config, plant, realism, seed)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_description.realism import (
    DEG,
    ImuProfile,
    LinkProfile,
    PlantDraw,
    Realism,
    RealismError,
    RealismProfile,
    ServoProfile,
    Tolerances,
    draw_plant,
    nominal_plant,
    profile_from_mapping,
)
from mecanum_description.robot import load_realism_profile

FloatArray = NDArray[np.float64]


def noise_rng(seed: int | None) -> np.random.Generator:
    """The generator of a run's noise (stream 1 of the seed; seed None counts as 0)."""
    return np.random.default_rng(np.random.SeedSequence([0 if seed is None else seed, 1]))


# --- the runtime models --------------------------------------------------------------------


def quantize(values: ArrayLike, unit: float) -> FloatArray:
    """Round to whole register units (``unit`` > 0), as the servo and IMU registers do."""
    return np.round(np.asarray(values, dtype=np.float64) / unit) * unit


def quantize_servo_state(
    positions_rad: ArrayLike, velocities_rad_s: ArrayLike, servo: ServoProfile
) -> tuple[FloatArray, FloatArray]:
    """Present Position (4096 ticks/rev) and Present Velocity (0.229 rpm) as the host reads them."""
    return (
        quantize(positions_rad, servo.position_unit_rad),
        quantize(velocities_rad_s, servo.velocity_unit_rad_s),
    )


def quantize_goal_velocity(goal_rad_s: ArrayLike, servo: ServoProfile) -> FloatArray:
    """Goal Velocity as the servo receives it: whole units of 0.229 rpm."""
    return quantize(goal_rad_s, servo.velocity_unit_rad_s)


class ImuModel:
    """The OpenCR IMU: noisy, biased, quantised rates and the yaw its firmware integrates.

    Args:
        profile: The IMU figures.
        plant: This robot's gyro bias and scale.
        rng: The run's noise generator.
    """

    def __init__(self, profile: ImuProfile, plant: PlantDraw, rng: np.random.Generator) -> None:
        self.profile = profile
        self.plant = plant
        self._rng = rng
        self.reset()

    def reset(self) -> None:
        """Back to the start-up state: initial bias, yaw zero (as after the board's boot)."""
        self.bias_rad_s = np.array(self.plant.gyro_bias_rad_s, dtype=np.float64)
        self._yaw_offset: float | None = None
        self._integrated_yaw = 0.0
        self._last_time_s: float | None = None

    def read(
        self,
        time_s: float,
        gyro_rad_s: ArrayLike,
        accel_m_s2: ArrayLike,
        quat_xyzw: ArrayLike,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """One reported sample from the true one.

        Args:
            time_s: Sample time, s (the bias walks and the yaw integrates over the gaps).
            gyro_rad_s: True angular rate, shape (3,).
            accel_m_s2: True specific force, shape (3,).
            quat_xyzw: True orientation, shape (4,).

        Returns:
            ``(gyro, accel, orientation_xyzw)`` as the board reports them: roll and pitch follow
            the accelerometer (the firmware's Madgwick filter keeps them), yaw is the integral
            of the reported z rate from the first sample on.
        """
        p = self.profile
        dt = 0.0 if self._last_time_s is None else max(0.0, time_s - self._last_time_s)
        self._last_time_s = time_s
        if dt > 0.0:
            walk = p.gyro_bias_random_walk_deg_s_rt_s * DEG * math.sqrt(dt)
            self.bias_rad_s = self.bias_rad_s + self._rng.normal(0.0, walk, 3)
        true_rate = np.asarray(gyro_rad_s, dtype=np.float64)
        sensed = true_rate * (
            self.plant.gyro_scale * p.gyro_lsb_rad_s / p.gyro_reported_rad_s_per_lsb
        )
        raw = (sensed + self.bias_rad_s) / p.gyro_lsb_rad_s
        raw = raw + self._rng.normal(0.0, p.gyro_noise_std_rad_s / p.gyro_lsb_rad_s, 3)
        lsb = np.clip(np.round(raw), -32768, 32767)
        lsb[np.abs(lsb) <= p.gyro_deadband_lsb] = 0.0
        gyro = lsb * p.gyro_reported_rad_s_per_lsb
        accel_true = np.asarray(accel_m_s2, dtype=np.float64)
        accel_raw = accel_true + self._rng.normal(0.0, p.accel_noise_std_m_s2, 3)
        full = 32767 * p.accel_lsb_m_s2
        accel = quantize(np.clip(accel_raw, -full, full), p.accel_lsb_m_s2)
        # Yaw: the integral of the reported rate; roll and pitch: the true tilt.
        self._integrated_yaw += float(gyro[2]) * dt
        x, y, z, w = (float(v) for v in np.asarray(quat_xyzw, dtype=np.float64))
        yaw_true = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        if self._yaw_offset is None:
            self._yaw_offset = yaw_true
        turn = self._yaw_offset + self._integrated_yaw - yaw_true
        c, s = math.cos(turn / 2.0), math.sin(turn / 2.0)
        # q_reported = q_z(turn) * q_true (a turn about the world z axis).
        orientation = np.array(
            [c * x - s * y, c * y + s * x, c * z + s * w, c * w - s * z], dtype=np.float64
        )
        return gyro, accel, orientation


@dataclass(frozen=True)
class CycleTiming:
    """The link's timing for one state cycle.

    Attributes:
        command_delay_s: When the cycle's command reaches the servos, after the state, s.
        missed: The cycle is lost: the servos keep the previous goal, the host sees the old state.
    """

    command_delay_s: float
    missed: bool


class LinkModel:
    """Per-cycle command latency (this robot's fixed part plus jitter) and missed cycles."""

    def __init__(self, profile: LinkProfile, plant: PlantDraw, rng: np.random.Generator) -> None:
        self.profile = profile
        self.plant = plant
        self._rng = rng

    def next_cycle(self) -> CycleTiming:
        """Draw the timing of the next cycle."""
        p = self.profile
        jitter = float(self._rng.uniform(0.0, p.command_jitter_s)) if p.command_jitter_s else 0.0
        missed = bool(self._rng.random() < p.missed_cycle_probability)
        return CycleTiming(self.plant.command_latency_s + jitter, missed)

    @property
    def mean_command_latency_s(self) -> float:
        """The mean command-to-servo delay of this robot, s."""
        return self.plant.command_latency_s + 0.5 * self.profile.command_jitter_s


class ServoLag:
    """First-order lag of each servo's velocity loop on its goal (exact discretisation)."""

    def __init__(self, time_constants_s: ArrayLike) -> None:
        self.tau_s = np.asarray(time_constants_s, dtype=np.float64)
        self.state = np.zeros(4)

    def reset(self) -> None:
        """At rest."""
        self.state = np.zeros(4)

    def step(self, goal: ArrayLike, dt_s: float) -> FloatArray:
        """Advance ``dt_s`` towards ``goal``; return the new state (the loop's set point)."""
        g = np.asarray(goal, dtype=np.float64)
        with np.errstate(divide="ignore"):
            alpha = np.where(self.tau_s > 0.0, 1.0 - np.exp(-dt_s / self.tau_s), 1.0)
        self.state = self.state + alpha * (g - self.state)
        return self.state


__all__ = [
    "DEG",
    "CycleTiming",
    "ImuModel",
    "ImuProfile",
    "LinkModel",
    "LinkProfile",
    "PlantDraw",
    "Realism",
    "RealismError",
    "RealismProfile",
    "ServoLag",
    "ServoProfile",
    "Tolerances",
    "draw_plant",
    "load_realism_profile",
    "noise_rng",
    "nominal_plant",
    "profile_from_mapping",
    "quantize",
    "quantize_goal_velocity",
    "quantize_servo_state",
]
