"""The logic behind the ``mecanum_sim`` node: commands in, fixed-period steps, state out.

Pure: no rclpy. The node hands over wheel commands (joint names, velocities, stamp) and asks for
steps; :class:`SimStepper` keeps the command in force (zeros after ``cmd_timeout`` of *sim* time),
decides whether a command releases the next lockstep step, and returns the state to publish.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mecanum_description.realism import PlantDraw, Realism, draw_plant
from mecanum_description.robot import load_realism_profile
from mecanum_description.wiring import load_wiring
from mecanum_kinematics.drive import JOINT_NAMES_DEFAULT
from mecanum_kinematics.odometry import Pose2D
from mecanum_kinematics.params import NodeParams, ParamSpec, param
from mecanum_sim.core import ImuReading, MecanumSim
from mecanum_sim.errors import SimError
from mecanum_sim.realistic import RealisticChain

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SimNodeConfig(NodeParams):
    """The ``mecanum_sim`` node's settings: its parameters, declared once."""

    config_file: str = param("", "robot YAML (empty: mecanum_description's config/robot.yaml)")
    xacro_file: str = param("", "robot xacro (empty: mecanum_description's urdf/...xacro)")
    timestep: float = param(0.0, "physics step, s (0: from the robot YAML)", 0.0, 0.02)
    publish_rate_hz: float = param(
        100.0, "state publishing (and lockstep) rate, Hz", 1.0, 1000.0, name="publish_rate"
    )
    real_time_factor: float = param(1.0, "paced mode: sim seconds per wall second", 0.01, 1000.0)
    lockstep: bool = param(False, "step only when the command for the last state arrived")
    lockstep_timeout_s: float = param(
        1.0,
        "lockstep: wall s to wait for the command answering the last state (then resend it once)",
        1e-3,
        3600.0,
        name="lockstep_timeout",
    )
    cmd_timeout_s: float = param(
        0.5,
        "zero the wheels after this long without a command, sim s",
        1e-3,
        60.0,
        name="cmd_timeout",
    )
    initial_x: float = param(0.0, "start (and reset) pose x, m", -1e3, 1e3)
    initial_y: float = param(0.0, "start (and reset) pose y, m", -1e3, 1e3)
    initial_yaw: float = param(0.0, "start (and reset) heading, rad", -10.0, 10.0)
    render_file: str = param("", "write a .gif/.mp4 of the run here on shutdown (empty: off)")
    render_fps: float = param(25.0, "video frames per simulated second", 1.0, 120.0)
    render_width: int = param(320, "video width, px", 16, 1280)
    render_height: int = param(240, "video height, px", 16, 960)
    odom_frame_id: str = param("odom", "frame of the ground-truth pose")
    base_frame_id: str = param("base_link", "frame of the robot body")
    imu_frame_id: str = param("imu_link", "frame of the IMU")
    frame_prefix: str = param(
        "", "prefix of every frame id this node publishes (e.g. 'r1/' for a second robot)"
    )

    def frame(self, frame_id: str) -> str:
        """A frame id with the frame prefix."""
        return self.frame_prefix + frame_id

    joint_names: tuple[str, ...] = param(
        tuple(JOINT_NAMES_DEFAULT),
        "joint names, order FL FR RL RR",
        length=4,
        name="wheel_joint_names",
    )

    realism_name: str = param(
        "ideal",
        "ideal: exact sensors, no link; realistic: the robot YAML's realism section",
        choices=("ideal", "realistic"),
        name="realism",
    )
    seed_value: int = param(
        -1,
        "realistic: robot as built drawn with this seed, and the noise seed (-1: nominal robot)",
        -1,
        2**31 - 1,
        name="seed",
    )

    @property
    def realism(self) -> Realism:
        """The simulation's fidelity."""
        return Realism(self.realism_name)

    @property
    def seed(self) -> int | None:
        """The realistic robot's seed; None: the nominal robot."""
        return None if self.seed_value < 0 else self.seed_value

    @property
    def timestep_s(self) -> float | None:
        """Physics step, s; None: the robot YAML's."""
        return self.timestep or None

    @property
    def period_s(self) -> float:
        """Period of the state publishing (and of the lockstep steps), s."""
        return 1.0 / self.publish_rate_hz

    @property
    def initial_pose(self) -> Pose2D:
        """Start (and reset) pose."""
        return Pose2D(self.initial_x, self.initial_y, self.initial_yaw)

    @property
    def render_size(self) -> tuple[int, int]:
        """Video size (width, height), px."""
        return (self.render_width, self.render_height)


SIM_PARAMS: tuple[ParamSpec, ...] = SimNodeConfig.specs()
"""The ``mecanum_sim`` node's parameters (derived from :class:`SimNodeConfig`)."""


@dataclass(frozen=True)
class SimState:
    """What the node publishes for one instant.

    Attributes:
        time_s: Sim time of the state (every message is stamped with it), s.
        wheel_positions: Wheel angles, rad, continuous, shape (4,).
        wheel_velocities: Wheel speeds, rad/s, shape (4,).
        pose: Ground-truth pose of ``base_link``.
        body_twist: ``(vx, vy, wz)`` in ``base_link``, shape (3,).
        imu: IMU sample.
    """

    time_s: float
    wheel_positions: FloatArray
    wheel_velocities: FloatArray
    pose: Pose2D
    body_twist: FloatArray
    imu: ImuReading


class SimStepper:
    """Steps a :class:`MecanumSim` by whole publishing periods under a wheel command.

    Args:
        sim: The simulation.
        period_s: Publishing period; one :meth:`advance` simulates this long, s.
        cmd_timeout_s: With no command for this long (sim time) the wheels get zero, s.
        joint_names: Wheel joint names in FL FR RL RR order (commands are matched by name).
        chain: The realistic link, servo and IMU chain (None: ideal, exact and instant).
    """

    def __init__(
        self,
        sim: MecanumSim,
        *,
        period_s: float,
        cmd_timeout_s: float,
        joint_names: Sequence[str],
        chain: RealisticChain | None = None,
    ) -> None:
        self.sim = sim
        self.chain = chain
        self.period_s = period_s
        self.cmd_timeout_s = cmd_timeout_s
        self.joint_names = tuple(joint_names)
        self._command = np.zeros(4)
        self._command_time_s: float | None = None
        self._order_cache: tuple[tuple[str, ...], list[int]] | None = None
        self.step_index = 0

    @property
    def time_s(self) -> float:
        """Sim time of the current state, s: ``step_index * period_s`` (no rounding drift)."""
        return self.step_index * self.period_s

    def reset(self, pose: Pose2D) -> None:
        """Robot back to ``pose`` at rest, time 0, no command."""
        self.sim.reset(pose)
        if self.chain is not None:
            self.chain.reset()
        self.step_index = 0
        self._command = np.zeros(4)
        self._command_time_s = None

    def on_command(self, names: Sequence[str], velocities: Sequence[float], stamp_s: float) -> bool:
        """Take a wheel command.

        Args:
            names: Joint names of the message (any order; must include the four wheels).
            velocities: Wheel speeds for those names, rad/s.
            stamp_s: The command's stamp: the time of the state it answers, s.

        Returns:
            True when the command answers the current state (``|stamp - time| < period / 2``):
            in lockstep that releases the next step. A malformed command (missing wheel,
            non-finite speed) is ignored and returns False; see :meth:`order_of`.
        """
        order = self.order_of(names)
        if order is None or len(velocities) != len(names):
            return False
        speeds = np.array([velocities[i] for i in order], dtype=np.float64)
        if not np.isfinite(speeds).all():
            return False
        self._command = speeds
        self._command_time_s = self.time_s
        return abs(stamp_s - self.time_s) < 0.5 * self.period_s

    def order_of(self, names: Sequence[str]) -> list[int] | None:
        """Indices of FL FR RL RR in ``names``, or None if a wheel is missing (cached)."""
        key = tuple(names)
        if self._order_cache is not None and self._order_cache[0] == key:
            return self._order_cache[1]
        try:
            order = [key.index(n) for n in self.joint_names]
        except ValueError:
            return None
        self._order_cache = (key, order)
        return order

    def command_in_force(self) -> FloatArray:
        """The wheel command for the next step: the last one, or zeros after the time-out."""
        received = self._command_time_s
        if received is None or self.command_timed_out:
            return np.zeros(4)
        return self._command

    @property
    def command_timed_out(self) -> bool:
        """True when commands came, then none for longer than ``cmd_timeout_s`` (sim time)."""
        received = self._command_time_s
        return received is not None and self.time_s - received > self.cmd_timeout_s + 1e-9

    def advance(self) -> None:
        """Simulate one period under the command in force."""
        if self.chain is not None:
            self.chain.advance(self.sim, self.command_in_force(), self.period_s)
        else:
            self.sim.step(self.command_in_force(), self.period_s)
        self.step_index += 1

    def state(self) -> SimState:
        """The state at the current time."""
        sim = self.sim
        if self.chain is not None:
            seen = self.chain.observation(sim)
            return SimState(
                time_s=self.time_s,
                wheel_positions=seen.wheel_positions,
                wheel_velocities=seen.wheel_velocities,
                pose=sim.pose,
                body_twist=sim.body_twist,
                imu=seen.imu,
            )
        return SimState(
            time_s=self.time_s,
            wheel_positions=sim.wheel_positions,
            wheel_velocities=sim.wheel_velocities,
            pose=sim.pose,
            body_twist=sim.body_twist,
            imu=sim.imu,
        )


def build_stepper(config: SimNodeConfig) -> SimStepper:
    """The node's simulation, at its initial pose.

    Raises:
        RobotConfigError: The robot YAML has a bad field.
        SimError: The model does not load, or the publishing period is not a whole number of
            physics steps.
    """
    sim, chain = build_sim(
        config.config_file or None,
        xacro_file=config.xacro_file or None,
        timestep_s=config.timestep_s,
        realism=config.realism,
        seed=config.seed,
    )
    problem = check_period(sim, config.period_s)
    if problem is not None:
        raise SimError(problem)
    stepper = SimStepper(
        sim,
        period_s=config.period_s,
        cmd_timeout_s=config.cmd_timeout_s,
        joint_names=config.joint_names,
        chain=chain,
    )
    stepper.reset(config.initial_pose)
    return stepper


def build_sim(
    config_file: str | Path | None,
    *,
    xacro_file: str | Path | None = None,
    timestep_s: float | None = None,
    realism: Realism = Realism.IDEAL,
    seed: int | None = None,
    plant: PlantDraw | None = None,
) -> tuple[MecanumSim, RealisticChain | None]:
    """The simulated robot and, when realistic, its signal chain.

    Ideal: the robot as described, no chain. Realistic: the robot drawn with ``seed`` from the
    YAML's ``realism.tolerances`` (``seed`` None: as described) and the chain of its
    ``realism`` section; reproducible from ``(config_file, realism, seed)``. ``plant`` (realistic
    only) replaces the seeded draw by a given robot as built. A ``wiring:`` section in
    ``config_file`` wires and assembles the simulated robot that way (see
    :mod:`mecanum_description.wiring`); wheel commands and readings stay in servo order.

    Raises:
        RobotConfigError: The robot YAML has a bad field.
        RealismError: Its ``realism:`` section has a bad field.
        SimError: The model does not load.
    """
    wiring = load_wiring(config_file)
    if realism is Realism.IDEAL:
        sim = MecanumSim.from_config(
            config_file, xacro_path=xacro_file, timestep_s=timestep_s, wiring=wiring
        )
        return sim, None
    profile = load_realism_profile(config_file)
    plant = plant if plant is not None else draw_plant(profile, seed)
    sim = MecanumSim.from_config(
        config_file, xacro_path=xacro_file, timestep_s=timestep_s, plant=plant, wiring=wiring
    )
    return sim, RealisticChain(profile, plant, seed=seed, timestep_s=sim.timestep_s)


def check_period(sim: MecanumSim, period_s: float) -> str | None:
    """Why a publishing period is not a whole number of physics steps, or None if it is."""
    steps = period_s / sim.timestep_s
    if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
        return (
            f"publishing period {period_s:g} s is not a whole number of physics steps "
            f"({sim.timestep_s:g} s): choose publish_rate so that it is"
        )
    return None


__all__ = [
    "SIM_PARAMS",
    "SimNodeConfig",
    "SimState",
    "SimStepper",
    "build_sim",
    "build_stepper",
    "check_period",
]
