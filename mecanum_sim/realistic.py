"""The realistic signal chain around a :class:`~mecanum_sim.core.MecanumSim`.

Pure (MuJoCo and numpy). :class:`RealisticChain` does per state cycle what the Pi - OpenCR -
servo chain does to a wheel command and to the state the host sees:

- the command reaches the servos after this robot's latency plus jitter (a missed cycle keeps
  the previous goal), as a Goal Velocity in whole register units, and each servo's velocity
  loop follows it with its own first-order lag;
- the servo state the host publishes for time t was read ``state_latency`` earlier, in whole
  position ticks and velocity units; the IMU sample is taken at the same moment and passes
  through :class:`~mecanum_sim.realism.ImuModel`; a missed cycle repeats the previous state.

The physics steps one step at a time here (the goal can change at any step), so a realistic run
costs a little Python per physics step; the ideal stepper does not use this module at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mecanum_kinematics.odometry import Pose2D
from mecanum_sim.core import ImuReading, MecanumSim
from mecanum_sim.realism import (
    ImuModel,
    LinkModel,
    PlantDraw,
    RealismProfile,
    ServoLag,
    noise_rng,
    quantize_goal_velocity,
    quantize_servo_state,
)

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Observation:
    """What the host sees of the robot for one state cycle.

    Attributes:
        wheel_positions: Present Position, rad (whole ticks), FL FR RL RR, (4,).
        wheel_velocities: Present Velocity, rad/s (whole units), (4,).
        imu: The board's IMU report.
    """

    wheel_positions: FloatArray
    wheel_velocities: FloatArray
    imu: ImuReading


class RealisticChain:
    """Link latency, servo registers and lag, and the IMU model, for one robot and seed.

    Args:
        profile: The realistic profile (the robot YAML's ``realism:`` section).
        plant: This robot as built (gyro bias/scale, servo lags, latency).
        seed: Seed of the run's noise (None: 0).
        timestep_s: Physics step, s.
    """

    def __init__(
        self, profile: RealismProfile, plant: PlantDraw, *, seed: int | None, timestep_s: float
    ) -> None:
        self.profile = profile
        self.plant = plant
        self.seed = seed
        self.timestep_s = timestep_s
        self.reset()

    def reset(self) -> None:
        """A fresh boot: noise streams from the seed, servos at rest, no pending command."""
        rng = noise_rng(self.seed)
        self.imu = ImuModel(self.profile.imu, self.plant, rng)
        self.link = LinkModel(self.profile.link, self.plant, rng)
        self.lag = ServoLag(self.plant.servo_time_constant_s)
        self._goal = np.zeros(4)
        self._pending: list[tuple[float, FloatArray]] = []
        self._observed: Observation | None = None
        self._imu_mark: tuple[float, FloatArray] | None = None

    def observe(self, sim: MecanumSim, time_s: float) -> Observation:
        """Sample the servo registers and the IMU now (the host's state for a later time)."""
        positions, velocities = quantize_servo_state(
            sim.wheel_positions, sim.wheel_velocities, self.profile.servo
        )
        true = sim.imu
        # The accelerometer: the mean over the state period (the chip's low-pass averages the
        # rollers' impulses between the board's reads), not the last physics step's.
        mark, self._imu_mark = self._imu_mark, (sim.time_s, sim.imu_velocity_world)
        mean = None if mark is None else sim.specific_force_since(*mark)
        accel_true = true.accel if mean is None else mean
        gyro, accel, orientation = self.imu.read(time_s, true.gyro, accel_true, true.orientation)
        return Observation(positions, velocities, ImuReading(gyro, accel, orientation))

    def advance(self, sim: MecanumSim, command: FloatArray, period_s: float) -> None:
        """Simulate one state period with ``command`` sent at its start.

        Args:
            sim: The simulation (at the time of the last published state).
            command: The host's wheel command for this cycle, rad/s, (4,).
            period_s: The state period, s.
        """
        dt = self.timestep_s
        start = sim.time_s
        timing = self.link.next_cycle()
        if not timing.missed:
            goal = quantize_goal_velocity(command, self.profile.servo)
            self._pending.append((start + timing.command_delay_s, goal))
        steps = max(1, round(period_s / dt))
        # The host's state for the end of the period was read state_latency before it.
        latency_steps = min(steps, round(self.profile.link.state_latency_s / dt))
        sample_at = steps - latency_steps
        observed: Observation | None = None
        for k in range(steps):
            if k == sample_at:
                observed = self.observe(sim, sim.time_s)
            now = sim.time_s + 0.5 * dt
            while self._pending and self._pending[0][0] <= now:
                self._goal = self._pending.pop(0)[1]
            sim.step(self.lag.step(self._goal, dt), dt, imu_window=False)
        if observed is None:
            observed = self.observe(sim, sim.time_s)
        if timing.missed and self._observed is not None:
            return  # the host keeps the state of the last good cycle
        self._observed = observed

    def observation(self, sim: MecanumSim) -> Observation:
        """The state the host has now (at start-up: a fresh sample)."""
        if self._observed is None:
            self._observed = self.observe(sim, sim.time_s)
        return self._observed

    @property
    def mean_command_latency_s(self) -> float:
        """This robot's mean command-to-servo delay, s."""
        return self.link.mean_command_latency_s


def yaw_of_quaternion(quat_xyzw: FloatArray) -> float:
    """Yaw of an ``(x, y, z, w)`` quaternion, rad."""
    x, y, z, w = (float(v) for v in quat_xyzw)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


__all__ = ["Observation", "Pose2D", "RealisticChain", "yaw_of_quaternion"]
