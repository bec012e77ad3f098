"""Closed-loop runs without ROS: controller -> drive limits -> plant, in lockstep.

The loop reproduces the ROS chain: the tracker computes a twist from the pose at ``t_k``, the
drive (:class:`mecanum_kinematics.drive.DriveCore`) limits it and turns it into wheel speeds, and
the plant applies it ``latency_steps`` control periods later (the real chain's command latency).
The plant is anything with the simulator's interface (:class:`Plant`): the MuJoCo
``mecanum_sim.MecanumSim`` or the exact :class:`KinematicPlant` here.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_kinematics.drive import DriveConfig, DriveCore
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.odometry import Pose2D, WheelOdometry, arc_displacement
from mecanum_trajectory.controller import ControllerConfig, TrackingController
from mecanum_trajectory.laws import ControlLaw
from mecanum_trajectory.metrics import TrackingErrors, tracking_errors
from mecanum_trajectory.trajectories import Trajectory

FloatArray = NDArray[np.float64]


class Plant(Protocol):
    """What the loop needs from a robot: the ``mecanum_sim.MecanumSim`` interface."""

    @property
    def pose(self) -> Pose2D:
        """True planar pose."""

    @property
    def wheel_positions(self) -> FloatArray:
        """Continuous wheel angles FL, FR, RL, RR, rad."""

    @property
    def geometry(self) -> MecanumGeometry:
        """The robot's geometry."""

    def step(self, wheel_speeds_rad_s: ArrayLike, seconds: float) -> None:
        """Advance by ``seconds`` with the given wheel speed commands."""

    def reset(self, pose: Pose2D | None = None) -> None:
        """Put the robot at ``pose`` (default origin), at rest."""


class KinematicPlant:
    """An ideal Mecanum robot: the wheels turn exactly as commanded, no slip, no inertia.

    Args:
        geometry: Wheel radius and spacing.
    """

    def __init__(self, geometry: MecanumGeometry) -> None:
        self._geometry = geometry
        self.reset()

    def reset(self, pose: Pose2D | None = None) -> None:
        """Put the robot at ``pose`` (default origin), at rest, wheel angles zero."""
        p = pose if pose is not None else Pose2D(0.0, 0.0, 0.0)
        self._pose = np.array([p.x, p.y, p.yaw], dtype=np.float64)
        self._wheels = np.zeros(4)
        self._wheel_speeds = np.zeros(4)
        self.time_s = 0.0

    @property
    def geometry(self) -> MecanumGeometry:
        """The robot's geometry."""
        return self._geometry

    @property
    def pose(self) -> Pose2D:
        """True pose."""
        return Pose2D(float(self._pose[0]), float(self._pose[1]), float(self._pose[2]))

    @property
    def wheel_positions(self) -> FloatArray:
        """Wheel angles, rad."""
        return self._wheels.copy()

    @property
    def wheel_velocities(self) -> FloatArray:
        """Wheel speeds, rad/s."""
        return self._wheel_speeds.copy()

    def step(self, wheel_speeds_rad_s: ArrayLike, seconds: float) -> None:
        """Hold the wheel speeds for ``seconds``: the body moves along the exact arc."""
        w = np.asarray(wheel_speeds_rad_s, dtype=np.float64).reshape(4)
        delta = self._geometry.twist_from_wheel_speeds(w * seconds)
        self._pose = self._pose + arc_displacement(delta, float(self._pose[2]))
        self._wheels = self._wheels + w * seconds
        self._wheel_speeds = w
        self.time_s += seconds


class Feedback(enum.Enum):
    """Which pose the controller is fed (the thesis's two odometry sources)."""

    TRUE_POSE = "true_pose"
    """The simulator's ground truth (``/ground_truth/odom``)."""
    WHEEL_ODOMETRY = "wheel_odometry"
    """Wheel odometry from the wheel angles (``/odom``), what a real robot has."""


class PoseEstimator(Protocol):
    """A source of the pose fed back to the controller (e.g. an odometry with a gyro)."""

    def reset(self, plant: Plant, pose: Pose2D) -> None:
        """Start at ``pose`` with the plant's current readings."""

    def update(self, plant: Plant, t_s: float) -> Pose2D:
        """Read the plant after a step ending at ``t_s`` and return the estimate."""


@dataclass(frozen=True)
class ClosedLoopRun:
    """Record of one closed-loop run, one row per control step.

    Attributes:
        t_s: Trajectory time, shape (N,), s.
        actual: True pose ``(x, y, yaw)``, shape (N, 3).
        feedback: Pose the controller was given, shape (N, 3).
        reference: Desired pose at the same time, shape (N, 3).
        commands: Twist commands, shape (N, 3).
        errors: Errors of the true pose against the reference.
        limited_fraction: Share of steps in which a controller limit was active.
    """

    t_s: FloatArray
    actual: FloatArray
    feedback: FloatArray
    reference: FloatArray
    commands: FloatArray
    errors: TrackingErrors
    limited_fraction: float


def run_closed_loop(
    plant: Plant,
    trajectory: Trajectory,
    config: ControllerConfig,
    *,
    feedback: Feedback = Feedback.TRUE_POSE,
    latency_steps: int = 1,
    drive: DriveConfig | None = None,
    start_pose: Pose2D | None = None,
    settle_s: float = 0.0,
    odometry_scale: tuple[float, float, float] = (1.0, 1.0, 1.0),
    estimator: PoseEstimator | None = None,
    law: ControlLaw | None = None,
) -> ClosedLoopRun:
    """Run the controller against a plant until the trajectory ends (+ ``settle_s``).

    Args:
        plant: The robot (reset here to ``start_pose``).
        trajectory: The reference.
        config: Controller settings; ``control_rate_hz`` sets the step.
        feedback: True pose or wheel odometry.
        latency_steps: Control periods between computing a command and applying it.
        drive: Drive limits (default: the drive's defaults for the plant's geometry).
        start_pose: Where the robot starts; None: the trajectory's start pose.
        settle_s: Extra time after the end, s.
        odometry_scale: Calibration of the wheel odometry: factors on its body-frame
            ``(dx, dy, dyaw)`` increments (applied by mapping the wheel angles through
            ``J diag(scale) J_pinv``, so the odometry itself is unchanged).
        estimator: Another pose source to feed back instead (overrides ``feedback``).
        law: The control law (e.g. :class:`~mecanum_trajectory.laws.MpcTracker`); None: the
            feedback law with ``config``.

    Returns:
        The record; errors are against the true pose.
    """
    dt = config.period_s
    geometry = plant.geometry
    core = DriveCore(drive if drive is not None else DriveConfig.for_geometry(geometry))
    controller: ControlLaw | TrackingController = (
        law if law is not None else TrackingController(trajectory, config)
    )
    start = start_pose if start_pose is not None else trajectory.start_pose()
    plant.reset(start)
    odometry = WheelOdometry(geometry, max_wheel_speed=core.config.max_wheel_speed_rad_s)
    odometry.reset(start)
    calibration = geometry.jacobian @ np.diag(odometry_scale) @ geometry.inverse_jacobian
    odometry.update(calibration @ plant.wheel_positions, 0.0)
    estimate = start
    if estimator is not None:
        estimator.reset(plant, start)
    pending: deque[FloatArray] = deque(np.zeros(4) for _ in range(latency_steps))
    steps = math.ceil((trajectory.duration_s + settle_s) / dt) + 1
    t = np.arange(steps, dtype=np.float64) * dt
    actual, fed, reference, commands = (np.empty((steps, 3)) for _ in range(4))
    limited = 0
    for k in range(steps):
        truth = plant.pose
        pose = truth if feedback is Feedback.TRUE_POSE else odometry.pose
        pose = estimate if estimator is not None else pose
        out = controller.command(float(t[k]), pose)
        actual[k], fed[k], commands[k] = truth, pose, out.twist
        reference[k] = out.reference.pose
        limited += out.limited
        core.on_twist(out.twist, now_s=float(t[k]))
        pending.append(core.command(float(t[k])).wheel_speeds_rad_s)
        plant.step(pending.popleft(), dt)
        odometry.update(calibration @ plant.wheel_positions, float(t[k]) + dt)
        if estimator is not None:
            estimate = estimator.update(plant, float(t[k]) + dt)
    errors = tracking_errors(t, actual, reference, reference_path=trajectory.path(step_s=0.01).pose)
    return ClosedLoopRun(t, actual, fed, reference, commands, errors, limited / steps)
