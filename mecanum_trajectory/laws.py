"""The tracker's two control laws behind one interface, with their solve times and limit counts.

* ``feedback``: :class:`~mecanum_trajectory.controller.TrackingController` (feedforward plus
  proportional feedback, limits applied afterwards);
* ``mpc``: :class:`MpcTracker`, the model-predictive tracker of :mod:`mecanum_trajectory.mpc`
  with the feedback law as its fallback: a solve that fails or runs out of time is replaced by the
  feedback law's command for that step, counted and reported (the message says why).

Both measure the computation time of every step (``time.perf_counter``) and count the commands
that exceed the wheel-speed or wheel-acceleration limits, so the status and ``summary.json`` show
the two side by side.
"""

from __future__ import annotations

import enum
import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from mecanum_kinematics.frames import wrap_angle_of
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.odometry import Pose2D
from mecanum_trajectory.controller import ControllerConfig, ControlOutput, TrackingController
from mecanum_trajectory.mpc import MpcConfig, MpcController
from mecanum_trajectory.trajectories import Trajectory, TrajectorySample

FloatArray = NDArray[np.float64]


class ControllerKind(enum.Enum):
    """Which control law the tracker runs (parameter ``controller``)."""

    FEEDBACK = "feedback"
    MPC = "mpc"


class ControlLaw(Protocol):
    """What the tracker core needs from a control law."""

    stats: LawStats

    def command(
        self, t_s: float, pose: Pose2D, *, pose_time_s: float | None = None
    ) -> ControlOutput:
        """The body twist to send now (see ``TrackingController.command``)."""

    def stop(self, t_s: float) -> FloatArray:
        """Record a zero command and return it."""

    def reset(self) -> None:
        """Forget the past (the robot is taken to be at rest)."""


SOLVE_TIME_WINDOW = 10_000
"""Solve times kept for the percentiles: 200 s of steps at 50 Hz."""


@dataclass
class LawStats:
    """Per-step figures of a control law.

    Attributes:
        geometry: For the wheel speeds of the commands.
        max_wheel_speed_rad_s: The wheel-speed limit the commands are checked against.
        max_wheel_accel_rad_s2: The wheel-acceleration limit.
        period_s: Control period, s.
        solve_times_s: Computation time of each of the last :data:`SOLVE_TIME_WINDOW` steps, s
            (bounded: a long run's status would otherwise sort an ever longer list).
        steps: Steps so far.
        fallbacks: Steps whose MPC solve failed and the feedback law answered.
        wheel_speed_excess: Commands with a wheel speed beyond the limit.
        wheel_accel_excess: Commands whose wheel-speed change exceeds the limit.
        last_fallback: Why the last fallback happened ("" if none).
    """

    geometry: MecanumGeometry
    max_wheel_speed_rad_s: float
    max_wheel_accel_rad_s2: float
    period_s: float
    solve_times_s: deque[float] = field(default_factory=lambda: deque(maxlen=SOLVE_TIME_WINDOW))
    steps: int = 0
    fallbacks: int = 0
    wheel_speed_excess: int = 0
    wheel_accel_excess: int = 0
    last_fallback: str = ""
    _last_wheels: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    _jacobian_rows: tuple[tuple[float, ...], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # Floats, not a (4, 3) matrix product: on four wheels numpy's overhead dominates.
        self._jacobian_rows = tuple(tuple(row) for row in self.geometry.jacobian.tolist())

    def note(self, twist: FloatArray, seconds: float) -> None:
        """Count one command and the time it took."""
        self.solve_times_s.append(seconds)
        self.steps += 1
        vx, vy, wz = twist.tolist()
        wheels = tuple(r[0] * vx + r[1] * vy + r[2] * wz for r in self._jacobian_rows)
        tolerance = 1.0 + 1e-6
        if max(abs(w) for w in wheels) > self.max_wheel_speed_rad_s * tolerance:
            self.wheel_speed_excess += 1
        change = max(abs(w - last) for w, last in zip(wheels, self._last_wheels, strict=True))
        if change / self.period_s > self.max_wheel_accel_rad_s2 * tolerance:
            self.wheel_accel_excess += 1
        self._last_wheels = wheels

    def note_stop(self) -> None:
        """A zero command (a stop) was sent: later changes count from rest."""
        self._last_wheels = (0.0, 0.0, 0.0, 0.0)

    def percentile_s(self, q: float) -> float | None:
        """The q-th percentile of the recent solve times, s (None before the first step)."""
        if not self.solve_times_s:
            return None
        return float(np.percentile(np.asarray(self.solve_times_s), q))


class FeedbackLaw:
    """The feedforward plus feedback law, timed and counted."""

    def __init__(self, trajectory: Trajectory, config: ControllerConfig, stats: LawStats) -> None:
        self.controller = TrackingController(trajectory, config)
        self.stats = stats

    def command(
        self, t_s: float, pose: Pose2D, *, pose_time_s: float | None = None
    ) -> ControlOutput:
        """The feedback law's command (see ``TrackingController.command``)."""
        started = time.perf_counter()
        out = self.controller.command(t_s, pose, pose_time_s=pose_time_s)
        self.stats.note(out.twist, time.perf_counter() - started)
        return out

    def stop(self, t_s: float) -> FloatArray:
        """Record a zero command and return it."""
        self.stats.note_stop()
        return self.controller.stop(t_s)

    def reset(self) -> None:
        """Forget the past commands and the integral."""
        self.stats.note_stop()
        self.controller.reset()


class MpcTracker:
    """The model-predictive tracker with the feedback law as its fallback.

    Args:
        trajectory: The reference.
        config: The MPC's model, horizon, weights and limits.
        fallback: The feedback law's config (same geometry, rate and latency).
        stats: Where the per-step figures go.
    """

    def __init__(
        self,
        trajectory: Trajectory,
        config: MpcConfig,
        fallback: ControllerConfig,
        stats: LawStats,
    ) -> None:
        self.mpc = MpcController(trajectory, config)
        self.feedback = TrackingController(trajectory, fallback)
        self.trajectory = trajectory
        self.stats = stats

    def command(
        self, t_s: float, pose: Pose2D, *, pose_time_s: float | None = None
    ) -> ControlOutput:
        """The MPC's first command, or the feedback law's if the solve failed.

        The pose is taken as measured at ``pose_time_s`` (default ``t_s``); the MPC predicts
        from there over its modelled latency.
        """
        started = time.perf_counter()
        measured_s = t_s if pose_time_s is None else pose_time_s
        step = self.mpc.solve(measured_s, pose)
        if step.solved:
            twist = step.twist
            # Keep the fallback's history of commands in flight up to date.
            self.feedback.record(t_s, twist)
            now_ref = self.trajectory.sample(measured_s)
            limited = False
        else:
            out = self.feedback.command(t_s, pose, pose_time_s=pose_time_s)
            twist, now_ref, limited = out.twist, out.reference, out.limited
            self.stats.fallbacks += 1
            self.stats.last_fallback = f"MPC solve {step.status} after {step.iterations} iterations"
        self.mpc.record(twist)
        self.stats.note(twist, time.perf_counter() - started)
        return _output(twist, now_ref, pose, limited)

    def stop(self, t_s: float) -> FloatArray:
        """Record a zero command and return it."""
        self.stats.note_stop()
        self.mpc.record(np.zeros(3))
        return self.feedback.stop(t_s)

    def reset(self) -> None:
        """Forget the past (the robot is taken to be at rest)."""
        self.stats.note_stop()
        self.mpc.reset()
        self.feedback.reset()


def _output(
    twist: FloatArray, reference: TrajectorySample, pose: Pose2D, limited: bool
) -> ControlOutput:
    x, y, yaw = reference.pose.tolist()
    error = math.hypot(x - pose.x, y - pose.y)
    heading = wrap_angle_of(pose.yaw - yaw)
    return ControlOutput(np.asarray(twist, dtype=np.float64), reference, error, heading, limited)


def make_law(
    kind: ControllerKind,
    trajectory: Trajectory,
    config: ControllerConfig,
    mpc: MpcConfig | None = None,
) -> ControlLaw:
    """The control law of the given kind, with fresh statistics.

    Args:
        kind: Feedback or MPC.
        trajectory: The reference.
        config: The feedback law's config (also the MPC's fallback).
        mpc: The MPC's config (required for ``ControllerKind.MPC``).

    Raises:
        ValueError: MPC asked for without an ``MpcConfig``.
    """
    accel = mpc.max_wheel_accel_rad_s2 if mpc is not None else MpcConfig().max_wheel_accel_rad_s2
    stats = LawStats(config.geometry, config.max_wheel_speed_rad_s, accel, config.period_s)
    if kind is ControllerKind.FEEDBACK:
        return FeedbackLaw(trajectory, config, stats)
    if mpc is None:
        msg = "the MPC law needs an MpcConfig"
        raise ValueError(msg)
    return MpcTracker(trajectory, mpc, config, stats)
