"""The logic of the ``trajectory_tracker`` node, without ROS: start, run, stall, finish.

:class:`TrackerCore` is fed odometry (pose + stamp) and asked for a command at each control
instant (a timer tick, or each odometry message in lockstep). It waits for the first odometry
(bounded), starts the trajectory at that stamp + ``start_delay``, stops the robot when odometry
stops arriving and continues or aborts when it resumes, and finishes with a zero command and a
status of ``done``. :data:`TRACKER_PARAMS` is the node's parameter table.
"""

from __future__ import annotations

import enum
import json
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mecanum_description import DEFAULT_ROBOT
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.odometry import Pose2D
from mecanum_kinematics.params import NodeParams, ParamSpec, param
from mecanum_trajectory.controller import ControllerConfig
from mecanum_trajectory.laws import ControlLaw, ControllerKind, make_law
from mecanum_trajectory.mpc import SERVO_TIME_CONSTANT_S, MpcConfig
from mecanum_trajectory.trajectories import (
    TRAJECTORY_NAMES,
    Trajectory,
    TrajectoryLimits,
    TrajectorySample,
    Transformed,
    lap_count,
    make_trajectory,
)

FloatArray = NDArray[np.float64]

RESUME_SEARCH_AHEAD_S = 1.0
"""How far past the hold a resumed run looks for the robot, s: beyond the 0.5 s the drive
keeps its last command plus the stop."""
RESUME_SEARCH_STEP_S = 0.002
"""Time step of that search, s (0.4 mm at 0.2 m/s)."""

_ROBOT = DEFAULT_ROBOT
_LIMITS = _ROBOT.limits
_MPC = MpcConfig()  # the MPC's default weights


@dataclass(frozen=True)
class TrackerParams(NodeParams):
    """The ``trajectory_tracker`` node's parameters, declared once (see :mod:`..params`).

    The fields give the ROS parameters (names, defaults, ranges, descriptions), their validation
    and the typed config; :meth:`controller_config` and :meth:`reference` derive the controller's
    gains and limits and the trajectory from them.
    """

    trajectory: str = param(
        "lemniscate",
        f"{'|'.join(TRAJECTORY_NAMES)} or a waypoint file (.csv/.yaml: x, y[, yaw][, t])",
    )
    heading: str = param("fixed", "heading mode", choices=("fixed", "tangent"))
    heading_yaw_rad: float = param(
        0.0, "fixed yaw, or offset to the travel direction, rad", -7.0, 7.0, name="heading_yaw"
    )
    laps: int = param(1, "number of laps", 1, 10000)
    peak_speed_m_s: float = param(
        0.2, "peak reference speed (square: cruise), m/s", 1e-3, 10.0, name="peak_speed"
    )
    lemniscate_a_m: float = param(
        1.0, "lemniscate half width a, m", 1e-3, 100.0, name="lemniscate_a"
    )
    lemniscate_b_m: float = param(
        0.5, "lemniscate half height b, m", 1e-3, 100.0, name="lemniscate_b"
    )
    circle_radius_m: float = param(0.5, "circle radius, m", 1e-3, 100.0, name="circle_radius")
    circle_clockwise: bool = param(True, "circle direction (the thesis's equations: clockwise)")
    square_side_m: float = param(1.0, "square side, m", 1e-3, 100.0, name="square_side")
    square_accel_m_s2: float = param(
        0.25, "peak acceleration along a side, m/s^2", 1e-3, 100.0, name="square_accel"
    )
    turn_rate_rad_s: float = param(
        1.0, "top yaw rate of the square's corner turns, rad/s", 1e-3, 100.0, name="turn_rate"
    )
    ramp_time_s: float = param(
        2.0, "soft start/stop of lemniscate, circle, s", 0.0, 600.0, name="ramp_time"
    )
    fit_to_limits: bool = param(True, "slow an infeasible trajectory down (false: refuse it)")
    reference_wheel_margin: float = param(
        0.85,
        "share of max_wheel_speed the reference may use (the rest is for feedback)",
        0.05,
        1.0,
    )
    relative_to_start_pose: bool = param(False, "move the trajectory to start at the robot's pose")
    kp_1_s: float = param(20.0, "position gain Kp, 1/s", 0.0, 1000.0, name="kp")
    ki_1_s2: float = param(0.0, "position integral gain Ki, 1/s^2", 0.0, 1000.0, name="ki")
    k_yaw_1_s: float = param(20.0, "heading gain K_yaw, 1/s", 0.0, 1000.0, name="k_yaw")
    ki_yaw_1_s2: float = param(0.0, "heading integral gain, 1/s^2", 0.0, 1000.0, name="ki_yaw")
    max_linear_speed_m_s: float = param(
        _LIMITS.max_linear_speed_m_s,
        "largest |(vx, vy)| commanded, m/s",
        1e-4,
        100.0,
        name="max_linear_speed",
    )
    max_angular_speed_rad_s: float = param(
        _LIMITS.max_angular_speed_rad_s,
        "largest |wz| commanded, rad/s",
        1e-4,
        100.0,
        name="max_angular_speed",
    )
    max_wheel_speed_rad_s: float = param(
        _ROBOT.servo.velocity_limit_rad_s,
        "largest |wheel speed|, rad/s",
        1e-3,
        1e3,
        name="max_wheel_speed",
    )
    max_linear_accel_m_s2: float = param(
        2.0, "largest change of (vx, vy), m/s^2", 1e-3, 1000.0, name="max_linear_accel"
    )
    max_angular_accel_rad_s2: float = param(
        10.0, "largest change of wz, rad/s^2", 1e-3, 1000.0, name="max_angular_accel"
    )
    latency_s: float = param(
        0.02, "pose measurement to command effect, s (compensated)", 0.0, 5.0, name="latency"
    )
    control_rate_hz: float = param(
        50.0, "commands per second (timer mode), Hz", 1.0, 1000.0, name="control_rate"
    )
    wheel_radius_m: float = param(0.04, "wheel rolling radius, m", 1e-3, 1.0, name="wheel_radius")
    lx_m: float = param(0.10, "half wheelbase, m", 0.0, 5.0, name="lx")
    ly_m: float = param(0.12, "half track, m", 0.0, 5.0, name="ly")
    controller: str = param(
        "feedback",
        "control law: feedback (feedforward + P) or mpc (constrained model-predictive)",
        choices=tuple(kind.value for kind in ControllerKind),
    )
    mpc_horizon: int = param(25, "MPC horizon, control periods", 2, 200)
    servo_time_constant_s: float = param(
        SERVO_TIME_CONSTANT_S,
        "first-order lag of a wheel behind its command, modelled by the MPC, s",
        0.0,
        1.0,
        name="servo_time_constant",
    )
    servo_dead_time_s: float = param(
        0.0,
        "delay of a wheel's response behind its command beyond latency, modelled by the MPC, s",
        0.0,
        1.0,
        name="servo_dead_time",
    )
    max_wheel_accel_rad_s2: float = param(
        _LIMITS.max_wheel_acceleration_rad_s2,
        "largest wheel acceleration the MPC commands, rad/s^2",
        1e-3,
        1e4,
        name="max_wheel_accel",
    )
    mpc_position_weight: float = param(
        _MPC.position_weight_1_m2, "MPC weight Q of the position error, 1/m^2", 1e-6, 1e12
    )
    mpc_yaw_weight: float = param(
        _MPC.yaw_weight_1_rad2, "MPC weight of the heading error, 1/rad^2", 0.0, 1e12
    )
    mpc_input_weight: float = param(
        _MPC.input_weight, "MPC weight r of wheel speeds off the reference's, 1/(rad/s)^2", 0.0, 1e9
    )
    mpc_rate_weight: float = param(
        _MPC.rate_weight,
        "MPC weight s of changes per period of the wheel speeds off the reference's, 1/(rad/s)^2",
        0.0,
        1e9,
    )
    mpc_terminal_factor: float = param(
        _MPC.terminal_factor, "MPC weight of the last predicted pose, times Q", 1e-6, 1e6
    )
    mpc_disturbance_gain: float = param(
        _MPC.disturbance_gain,
        "MPC share of each prediction error added to its slip estimate (0: no integral action)",
        0.0,
        1.0,
    )
    mpc_time_limit_s: float = param(
        0.015,
        "wall-clock limit of one MPC solve, s (0: none, as lockstep runs need to be deterministic)",
        0.0,
        1.0,
        name="mpc_time_limit",
    )
    odom_topic: str = param("odom", "odometry to follow (ground_truth/odom in simulation)")
    start_delay_s: float = param(
        1.0, "wait after the first odometry before starting, s", 0.0, 3600.0, name="start_delay"
    )
    first_odom_timeout_s: float = param(
        30.0, "give up without odometry after, s", 0.1, 1e5, name="first_odom_timeout"
    )
    odom_timeout_s: float = param(
        0.5, "stop the robot after no odometry for, s", 1e-3, 60.0, name="odom_timeout"
    )
    on_odometry_resume: str = param(
        "continue",
        "after an odometry stall: continue (from where the robot is) or abort",
        choices=("continue", "abort"),
    )
    exit_when_done: bool = param(False, "exit the process when done or aborted")
    use_stamped_cmd_vel: bool = param(False, "publish geometry_msgs/TwistStamped, not Twist")
    command_on_odometry: bool = param(
        False,
        "one command per odometry message, stamped with its stamp (lockstep), not a timer",
    )
    frame_id: str = param("odom", "frame of the reference pose and path")
    reference_child_frame_id: str = param("base_link_reference", "reference child frame")
    frame_prefix: str = param(
        "", "prefix of every frame id this node publishes (e.g. 'r1/' for a second robot)"
    )

    @property
    def frame(self) -> str:
        """Frame of the reference pose and path, with the frame prefix."""
        return self.frame_prefix + self.frame_id

    @property
    def reference_child_frame(self) -> str:
        """The reference's child frame, with the frame prefix."""
        return self.frame_prefix + self.reference_child_frame_id

    path_step_s: float = param(
        0.05, "time between poses of /trajectory/path, s", 1e-3, 10.0, name="path_step"
    )

    @property
    def on_resume(self) -> ResumePolicy:
        """What to do when odometry resumes after a stall."""
        return ResumePolicy(self.on_odometry_resume)

    def controller_config(self) -> ControllerConfig:
        """The feedback controller's gains and limits.

        Raises:
            GeometryError, ControllerError: Bad geometry or controller values.
        """
        return ControllerConfig(
            geometry=MecanumGeometry(self.wheel_radius_m, self.lx_m, self.ly_m),
            kp_1_s=self.kp_1_s,
            ki_1_s2=self.ki_1_s2,
            k_yaw_1_s=self.k_yaw_1_s,
            ki_yaw_1_s2=self.ki_yaw_1_s2,
            max_linear_speed_m_s=self.max_linear_speed_m_s,
            max_angular_speed_rad_s=self.max_angular_speed_rad_s,
            max_wheel_speed_rad_s=self.max_wheel_speed_rad_s,
            max_linear_accel_m_s2=self.max_linear_accel_m_s2,
            max_angular_accel_rad_s2=self.max_angular_accel_rad_s2,
            latency_s=self.latency_s,
            control_rate_hz=self.control_rate_hz,
        )

    @property
    def controller_kind(self) -> ControllerKind:
        """The control law."""
        return ControllerKind(self.controller)

    def mpc_config(self) -> MpcConfig:
        """The MPC's model, horizon and limits (used with ``controller: mpc``).

        Raises:
            GeometryError, ControllerError: Bad geometry or MPC values.
        """
        return MpcConfig(
            geometry=MecanumGeometry(self.wheel_radius_m, self.lx_m, self.ly_m),
            control_rate_hz=self.control_rate_hz,
            horizon_steps=self.mpc_horizon,
            latency_s=self.latency_s,
            servo_time_constant_s=self.servo_time_constant_s,
            dead_time_s=self.servo_dead_time_s,
            max_wheel_speed_rad_s=self.max_wheel_speed_rad_s,
            max_wheel_accel_rad_s2=self.max_wheel_accel_rad_s2,
            max_linear_speed_m_s=self.max_linear_speed_m_s,
            max_angular_speed_rad_s=self.max_angular_speed_rad_s,
            position_weight_1_m2=self.mpc_position_weight,
            yaw_weight_1_rad2=self.mpc_yaw_weight,
            input_weight=self.mpc_input_weight,
            rate_weight=self.mpc_rate_weight,
            terminal_factor=self.mpc_terminal_factor,
            disturbance_gain=self.mpc_disturbance_gain,
            time_limit_s=self.mpc_time_limit_s,
        )

    def reference(self) -> Trajectory:
        """The trajectory these parameters describe, fitted to the reference limits.

        Raises:
            TrajectoryError: Unknown trajectory, unreadable waypoint file, or an infeasible
                trajectory with ``fit_to_limits`` false.
            GeometryError, ControllerError: Bad geometry or controller values.
        """
        return make_trajectory(
            self.trajectory,
            heading=self.heading,
            yaw_rad=self.heading_yaw_rad,
            laps=self.laps,
            peak_speed_m_s=self.peak_speed_m_s,
            lemniscate_a_m=self.lemniscate_a_m,
            lemniscate_b_m=self.lemniscate_b_m,
            circle_radius_m=self.circle_radius_m,
            clockwise=self.circle_clockwise,
            square_side_m=self.square_side_m,
            accel_m_s2=self.square_accel_m_s2,
            turn_rate_rad_s=self.turn_rate_rad_s,
            ramp_s=self.ramp_time_s,
            limits=reference_limits(self.controller_config(), margin=self.reference_wheel_margin),
            fit_to_limits=self.fit_to_limits,
        )


TRACKER_PARAMS: tuple[ParamSpec, ...] = TrackerParams.specs()
"""The ``trajectory_tracker`` node's parameters (derived from :class:`TrackerParams`)."""


class TrackerState(enum.Enum):
    """Phase of a tracking run (the ``state`` of ``/trajectory/status``)."""

    WAITING = "waiting"
    RUNNING = "running"
    DONE = "done"
    ABORTED = "aborted"


class ResumePolicy(enum.Enum):
    """What to do when odometry resumes after a stall."""

    CONTINUE = "continue"
    ABORT = "abort"


def reference_limits(config: ControllerConfig, *, margin: float = 0.85) -> TrajectoryLimits:
    """Limits for a reference that leave the controller ``1 - margin`` of headroom for feedback.

    Args:
        config: The controller's limits.
        margin: Share of each speed limit the reference may use; accelerations get half.
    """
    return TrajectoryLimits(
        max_linear_speed_m_s=config.max_linear_speed_m_s,
        max_angular_speed_rad_s=margin * config.max_angular_speed_rad_s,
        max_linear_accel_m_s2=0.5 * config.max_linear_accel_m_s2,
        max_angular_accel_rad_s2=0.5 * config.max_angular_accel_rad_s2,
        max_wheel_speed_rad_s=margin * config.max_wheel_speed_rad_s,
        geometry=config.geometry,
    )


@dataclass(frozen=True)
class TrackerStep:
    """What to publish at one control instant.

    Attributes:
        twist: Body twist to command, or None to publish nothing (no odometry yet, or finished
            and the final zero already sent).
        stamp_s: Stamp for the command, s (node clock / odometry stamp).
        reference: The reference at the pose's time, once per odometry sample while running
            (the sample the tracker's own error is taken on), else None.
        reference_stamp_s: Stamp for the reference: the time it is the reference for, i.e.
            the stamp of the pose it was compared with. In lockstep it equals ``stamp_s``; on a
            paced clock the command goes out later than the pose it answers, and stamping the
            reference with the command's time would shift it against the actual pose by that
            delay (an analysis of the bag would see the speed times the delay as extra error).
        messages: Info lines to log (start, finish with metrics).
        warnings: Warning lines to log (stall, time-out, abort).
        status_changed: The status changed; publish it now.
    """

    twist: FloatArray | None
    stamp_s: float
    reference: TrajectorySample | None
    messages: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    status_changed: bool = False
    reference_stamp_s: float | None = None


class TrackerCore:
    """State machine of a tracking run.

    Args:
        params: The node's parameters (trajectory, controller, timing).
        now_s: Clock time at construction, s (starts the bounded wait for odometry).
        trajectory: The reference, if already built from ``params`` (else it is built here).

    Raises:
        TrajectoryError, GeometryError, ControllerError: See :meth:`TrackerParams.reference`.
    """

    def __init__(
        self, params: TrackerParams, *, now_s: float, trajectory: Trajectory | None = None
    ) -> None:
        self.params = params
        self._controller_config = params.controller_config()
        self._mpc_config = (
            params.mpc_config() if params.controller_kind is ControllerKind.MPC else None
        )
        self._reference = trajectory if trajectory is not None else params.reference()
        self.trajectory = self._reference
        self.state = TrackerState.WAITING
        self._created_s = now_s
        self._controller: ControlLaw | None = None
        self._fallbacks_logged = 0
        self._start_s: float | None = None  # clock time of trajectory time 0
        self._pose: Pose2D | None = None
        self._pose_stamp_s = 0.0
        self._pose_received_s = 0.0
        self._stalled_since_s: float | None = None
        self._stalls = 0
        self._stalled_total_s = 0.0
        self._last_counted_stamp: float | None = None
        self._t_s = 0.0
        self._errors_sum = 0.0
        self._errors_n = 0
        self._errors_max = 0.0
        self._final_sent = False

    @property
    def finished(self) -> bool:
        """True once the run is done or aborted."""
        return self.state in (TrackerState.DONE, TrackerState.ABORTED)

    def waiting_message(self) -> str:
        """What the tracker waits for at start-up (one log line)."""
        p = self.params
        return (
            f"waiting for odometry on {p.odom_topic} (up to {p.first_odom_timeout_s:g} s) to "
            f"start '{self.trajectory.name}' ({self.trajectory.duration_s:.2f} s)"
        )

    @property
    def lap_duration_s(self) -> float:
        """Duration of one lap, s."""
        return self.trajectory.duration_s / lap_count(self.trajectory)

    def path(self, step_s: float) -> TrajectorySample:
        """The reference path for display: two laps at most (later laps retrace them).

        Args:
            step_s: Time between poses, s (raised so that there are at most 20 000 poses).
        """
        laps = lap_count(self.trajectory)
        span = self.trajectory.duration_s * min(1.0, 2.0 / laps)
        step = max(step_s, span / 20_000)
        return self.trajectory.sample(np.append(np.arange(0.0, span, step), span))

    def status(self) -> dict[str, object]:
        """The ``/trajectory/status`` object."""
        duration = self.trajectory.duration_s
        progress = min(1.0, max(0.0, self._t_s / duration)) if duration > 0 else 1.0
        if self.state is TrackerState.DONE:
            progress = 1.0
        laps = lap_count(self.trajectory)
        return {
            "state": self.state.value,
            "t_s": round(self._t_s, 6),
            "progress": round(progress, 6),
            "lap": min(laps, int(progress * laps) + 1),
            "laps": laps,
            "lap_duration_s": round(self.lap_duration_s, 6),
            "duration_s": round(duration, 6),
            "trajectory": self.trajectory.name,
            "heading": self.params.heading,
            "mean_error_m": self.mean_error_m,
            "max_error_m": self._errors_max,
            "stalls": self._stalls,
            "stalled_s": round(self._stalled_total_s, 6),
            **self.controller_figures(),
        }

    def controller_figures(self) -> dict[str, object]:
        """The control law and its per-step figures (status and ``summary.json`` keys)."""
        stats = self._controller.stats if self._controller is not None else None
        return {
            "controller": self.params.controller,
            "controller_solve_p50_s": stats.percentile_s(50.0) if stats else None,
            "controller_solve_p99_s": stats.percentile_s(99.0) if stats else None,
            "controller_fallbacks": stats.fallbacks if stats else 0,
            "controller_steps": stats.steps if stats else 0,
            "controller_wheel_speed_excess": stats.wheel_speed_excess if stats else 0,
            "controller_wheel_accel_excess": stats.wheel_accel_excess if stats else 0,
        }

    def status_json(self) -> str:
        """The status as one JSON object."""
        return json.dumps(self.status(), sort_keys=True)

    @property
    def mean_error_m(self) -> float:
        """Mean distance of the fed-back pose to the reference so far, m."""
        return self._errors_sum / self._errors_n if self._errors_n else 0.0

    def on_odometry(self, pose: Pose2D, *, stamp_s: float, now_s: float) -> tuple[str, ...]:
        """Take an odometry sample; returns warnings to log (e.g. an abort on resume)."""
        warnings: tuple[str, ...] = ()
        if self._pose is None:
            self._start_s = stamp_s + self.params.start_delay_s
            if self.params.relative_to_start_pose:
                self.trajectory = Transformed.starting_at(self._reference, pose)
            self._controller = make_law(
                self.params.controller_kind,
                self.trajectory,
                self._controller_config,
                self._mpc_config,
            )
        timeout = self.params.odom_timeout_s
        late = now_s - self._pose_received_s > timeout and self._pose is not None
        if self._stalled_since_s is None and self.state is TrackerState.RUNNING and late:
            # A stall no watchdog call saw: on sim time across a dead link the clock stops
            # with the odometry and jumps ahead when both come back, and the odometry may
            # come first. Dated and held as the watchdog would have.
            self._hold(self._pose_received_s + timeout)
        if self._stalled_since_s is not None and self.state is TrackerState.RUNNING:
            gap = now_s - self._stalled_since_s
            if self.params.on_resume is ResumePolicy.ABORT:
                self.state = TrackerState.ABORTED
                warnings = (f"odometry resumed after a {gap:.2f} s stall: aborting as configured",)
            else:
                assert self._start_s is not None
                # The reference held while the robot stood; it resumes from where the robot
                # is, so the stall costs time, not path.
                self._t_s = self._resume_time(pose)
                self._start_s = now_s - self._t_s
                if self._controller is not None:
                    self._controller.reset()  # the robot is at rest; old commands are stale
                warnings = (
                    f"odometry resumed after a {gap:.2f} s stall: continuing from "
                    f"t = {self._t_s:.2f} s",
                )
            self._stalls += 1
            self._stalled_total_s += max(0.0, gap)
            self._stalled_since_s = None
        self._pose = pose
        self._pose_stamp_s = stamp_s
        self._pose_received_s = now_s
        return warnings

    def _hold(self, since_s: float) -> None:
        """Stall from clock time ``since_s``: the reference holds there."""
        self._stalled_since_s = since_s
        if self._start_s is not None:
            self._t_s = min(max(0.0, since_s - self._start_s), self.trajectory.duration_s)

    def _resume_time(self, pose: Pose2D) -> float:
        """The trajectory time nearest the robot's pose, around where the reference held, s.

        Searched from ``odom_timeout`` (plus the pose's latency) before the hold, when the last
        odometry came, to :data:`RESUME_SEARCH_AHEAD_S` after it (the robot may have coasted
        on its last command until the drive's time-out); the earliest time wins a tie, so a
        trajectory that passes a point twice resumes on the pass it was on.
        """
        hold = self._t_s
        lo = max(0.0, hold - self.params.odom_timeout_s - RESUME_SEARCH_AHEAD_S)
        hi = min(self.trajectory.duration_s, hold + RESUME_SEARCH_AHEAD_S)
        if hi <= lo:
            return hold
        times = np.linspace(lo, hi, max(2, int((hi - lo) / RESUME_SEARCH_STEP_S) + 1))
        xy = self.trajectory.sample(times).pose[:, :2]
        distance = np.hypot(xy[:, 0] - pose.x, xy[:, 1] - pose.y)
        return float(times[int(np.argmin(distance))])

    @property
    def stalls(self) -> int:
        """Odometry stalls the run resumed from (or aborted at) so far."""
        return self._stalls

    @property
    def stalled_s(self) -> float:
        """Total time of those stalls, from each stop to the resumed odometry, s."""
        return self._stalled_total_s

    @property
    def has_odometry(self) -> bool:
        """True once the first odometry sample arrived."""
        return self._pose is not None

    def watchdog(self, now_s: float) -> TrackerStep | None:
        """Time-outs only: the bounded wait for the first odometry, and an odometry stall.

        Returns:
            A step to publish (a stop, an abort), or None when all is well.
        """
        if self.finished:
            return self._final(now_s) if not self._final_sent else None
        if self._pose is None:
            if now_s - self._created_s <= self.params.first_odom_timeout_s:
                return None
            self.state = TrackerState.ABORTED
            self._final_sent = True
            why = (
                f"no odometry on {self.params.odom_topic} within "
                f"{self.params.first_odom_timeout_s:g} s: aborting"
            )
            return TrackerStep(None, now_s, None, warnings=(why,), status_changed=True)
        age = now_s - self._pose_received_s
        if self.state is not TrackerState.RUNNING or age <= self.params.odom_timeout_s:
            return None
        assert self._controller is not None
        warnings: tuple[str, ...] = ()
        if self._stalled_since_s is None:
            # The stall began when the odometry had been missing for odom_timeout, not when
            # this watchdog noticed: on sim time across a dead link the clock stops with the
            # odometry and jumps ahead when both come back.
            self._hold(self._pose_received_s + self.params.odom_timeout_s)
            warnings = (
                f"no odometry on {self.params.odom_topic} for {age:.2f} s "
                f"(> {self.params.odom_timeout_s:g} s): robot stopped",
            )
        return TrackerStep(self._controller.stop(self._t_s), now_s, None, warnings=warnings)

    def step(self, now_s: float, *, fresh_odometry: bool = False) -> TrackerStep:
        """The command for clock time ``now_s`` (call at each control instant).

        Args:
            now_s: Clock time, s; in lockstep the stamp of the odometry just received.
            fresh_odometry: Called right after :meth:`on_odometry` (lockstep): no stall check,
                which would compare the stamp with the receiving clock.
        """
        alarm = self.watchdog(now_s) if not fresh_odometry else None
        if alarm is None and fresh_odometry and self.finished:
            alarm = self._final(now_s) if not self._final_sent else None
        if alarm is not None:
            return alarm
        if self.finished or self._pose is None or self._start_s is None:
            return TrackerStep(None, now_s, None)
        assert self._controller is not None
        t = now_s - self._start_s
        if t < 0.0:
            return TrackerStep(np.zeros(3), now_s, None)
        messages: tuple[str, ...] = ()
        if self.state is TrackerState.WAITING:
            self.state = TrackerState.RUNNING
            messages = (
                f"started '{self.trajectory.name}' ({self.params.heading} heading, "
                f"{lap_count(self.trajectory)} lap(s), {self.trajectory.duration_s:.2f} s)",
            )
        duration_s = self.trajectory.duration_s
        self._t_s = min(t, duration_s)
        if t >= duration_s:
            self.state = TrackerState.DONE
            return self._final(now_s)
        pose_t = self._pose_stamp_s - self._start_s
        out = self._controller.command(t, self._pose, pose_time_s=pose_t)
        fresh = self._last_counted_stamp != self._pose_stamp_s and pose_t >= 0.0
        if fresh:
            self._last_counted_stamp = self._pose_stamp_s
            self._errors_sum += out.position_error_m
            self._errors_n += 1
            self._errors_max = max(self._errors_max, out.position_error_m)
        warnings: tuple[str, ...] = ()
        stats = self._controller.stats
        if stats.fallbacks > self._fallbacks_logged:
            # Every fallback is counted; the log says the first and then every 50th.
            if self._fallbacks_logged == 0 or stats.fallbacks % 50 == 0:
                warnings = (
                    f"{stats.last_fallback}: the feedback law answered "
                    f"({stats.fallbacks} fallback(s) so far)",
                )
            self._fallbacks_logged = stats.fallbacks
        return TrackerStep(
            out.twist,
            now_s,
            out.reference if fresh else None,
            messages=messages,
            warnings=warnings,
            status_changed=bool(messages),
            reference_stamp_s=self._pose_stamp_s if fresh else None,
        )

    def _final(self, now_s: float) -> TrackerStep:
        if self._final_sent:
            return TrackerStep(None, now_s, None)
        self._final_sent = True
        if self.state is TrackerState.DONE:
            line = (
                f"done '{self.trajectory.name}' after {self._t_s:.2f} s: position error mean "
                f"{1e3 * self.mean_error_m:.3f} mm, max {1e3 * self._errors_max:.3f} mm "
                f"over {self._errors_n} odometry samples, {self._stalls} stall(s) "
                f"{self._stalled_total_s:.2f} s"
            )
            return TrackerStep(np.zeros(3), now_s, None, messages=(line,), status_changed=True)
        line = f"aborted '{self.trajectory.name}' at t = {self._t_s:.2f} s: robot stopped"
        return TrackerStep(np.zeros(3), now_s, None, warnings=(line,), status_changed=True)
