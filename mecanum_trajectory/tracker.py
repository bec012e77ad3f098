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
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mecanum_description import DEFAULT_ROBOT
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.odometry import Pose2D
from mecanum_kinematics.params import ParamSpec, ParamValue
from mecanum_trajectory.controller import TrackerConfig, TrackingController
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

TRACKER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        "trajectory",
        "lemniscate",
        f"{'|'.join(TRAJECTORY_NAMES)} or a waypoint file (.csv/.yaml: x, y[, yaw][, t])",
    ),
    ParamSpec("heading", "fixed", "heading mode", choices=("fixed", "tangent")),
    ParamSpec("heading_yaw", 0.0, "fixed yaw, or offset to the travel direction, rad", -7.0, 7.0),
    ParamSpec("laps", 1, "number of laps", 1, 10000),
    ParamSpec("peak_speed", 0.2, "peak reference speed (square: cruise), m/s", 1e-3, 10.0),
    ParamSpec("lemniscate_a", 1.0, "lemniscate half width a, m", 1e-3, 100.0),
    ParamSpec("lemniscate_b", 0.5, "lemniscate half height b, m", 1e-3, 100.0),
    ParamSpec("circle_radius", 0.5, "circle radius, m", 1e-3, 100.0),
    ParamSpec("circle_clockwise", True, "circle direction (the thesis's equations: clockwise)"),
    ParamSpec("square_side", 1.0, "square side, m", 1e-3, 100.0),
    ParamSpec("square_accel", 0.25, "peak acceleration along a side, m/s^2", 1e-3, 100.0),
    ParamSpec("turn_rate", 1.0, "top yaw rate of the square's corner turns, rad/s", 1e-3, 100.0),
    ParamSpec("ramp_time", 2.0, "soft start/stop of lemniscate, circle, s", 0.0, 600.0),
    ParamSpec("fit_to_limits", True, "slow an infeasible trajectory down (false: refuse it)"),
    ParamSpec(
        "reference_wheel_margin",
        0.85,
        "share of max_wheel_speed the reference may use (the rest is for feedback)",
        0.05,
        1.0,
    ),
    ParamSpec("relative_to_start_pose", False, "move the trajectory to start at the robot's pose"),
    ParamSpec("kp", 20.0, "position gain Kp, 1/s", 0.0, 1000.0),
    ParamSpec("ki", 0.0, "position integral gain Ki, 1/s^2", 0.0, 1000.0),
    ParamSpec("k_yaw", 20.0, "heading gain K_yaw, 1/s", 0.0, 1000.0),
    ParamSpec("ki_yaw", 0.0, "heading integral gain, 1/s^2", 0.0, 1000.0),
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
        "max_wheel_speed",
        DEFAULT_ROBOT.servo.velocity_limit_rad_s,
        "largest |wheel speed|, rad/s",
        1e-3,
        1e3,
    ),
    ParamSpec("max_linear_accel", 2.0, "largest change of (vx, vy), m/s^2", 1e-3, 1000.0),
    ParamSpec("max_angular_accel", 10.0, "largest change of wz, rad/s^2", 1e-3, 1000.0),
    ParamSpec("latency", 0.02, "pose measurement to command effect, s (compensated)", 0.0, 5.0),
    ParamSpec("control_rate", 50.0, "commands per second (timer mode), Hz", 1.0, 1000.0),
    ParamSpec("wheel_radius", 0.04, "wheel rolling radius, m", 1e-3, 1.0),
    ParamSpec("lx", 0.10, "half wheelbase, m", 0.0, 5.0),
    ParamSpec("ly", 0.12, "half track, m", 0.0, 5.0),
    ParamSpec("odom_topic", "odom", "odometry to follow (ground_truth/odom in simulation)"),
    ParamSpec("start_delay", 1.0, "wait after the first odometry before starting, s", 0.0, 3600.0),
    ParamSpec("first_odom_timeout", 30.0, "give up without odometry after, s", 0.1, 1e5),
    ParamSpec("odom_timeout", 0.5, "stop the robot after no odometry for, s", 1e-3, 60.0),
    ParamSpec(
        "on_odometry_resume",
        "continue",
        "after an odometry stall: continue (from where it stopped) or abort",
        choices=("continue", "abort"),
    ),
    ParamSpec("exit_when_done", False, "exit the process when done or aborted"),
    ParamSpec("use_stamped_cmd_vel", False, "publish geometry_msgs/TwistStamped, not Twist"),
    ParamSpec(
        "command_on_odometry",
        False,
        "one command per odometry message, stamped with its stamp (lockstep), not a timer",
    ),
    ParamSpec("frame_id", "odom", "frame of the reference pose and path"),
    ParamSpec("reference_child_frame_id", "base_link_reference", "reference child frame"),
    ParamSpec("path_step", 0.05, "time between poses of /trajectory/path, s", 1e-3, 10.0),
)  # fmt: skip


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


@dataclass(frozen=True)
class TrackerSettings:
    """Everything the tracker core needs, from the parameters.

    Attributes:
        trajectory: The reference (in its own frame; moved at start if ``relative_to_start``).
        heading: Heading mode name (for the status).
        controller: Controller gains and limits.
        start_delay_s: Delay from the first odometry to the start, s.
        first_odom_timeout_s: Bounded wait for the first odometry, s.
        odom_timeout_s: Odometry age that stops the robot, s.
        on_resume: Policy after a stall.
        relative_to_start: Move the trajectory so that it starts at the robot's first pose.
        odom_topic: Name of the odometry topic (for messages).
    """

    trajectory: Trajectory
    heading: str
    controller: TrackerConfig
    start_delay_s: float = 1.0
    first_odom_timeout_s: float = 30.0
    odom_timeout_s: float = 0.5
    on_resume: ResumePolicy = ResumePolicy.CONTINUE
    relative_to_start: bool = False
    odom_topic: str = "odom"


def settings_from_params(values: Mapping[str, ParamValue]) -> TrackerSettings:
    """Build the tracker's settings (and its trajectory) from validated parameter values.

    Raises:
        TrajectoryError: Unknown trajectory, unreadable waypoint file, or an infeasible
            trajectory with ``fit_to_limits`` false.
        GeometryError, ControllerError: Bad geometry or controller values.
    """

    def number(name: str) -> float:
        value = values[name]
        assert isinstance(value, (int, float))  # guaranteed by validate_value
        return float(value)

    geometry = MecanumGeometry(number("wheel_radius"), number("lx"), number("ly"))
    rate = number("control_rate")
    config = TrackerConfig(
        geometry=geometry,
        kp_1_s=number("kp"),
        ki_1_s2=number("ki"),
        k_yaw_1_s=number("k_yaw"),
        ki_yaw_1_s2=number("ki_yaw"),
        max_linear_speed_m_s=number("max_linear_speed"),
        max_angular_speed_rad_s=number("max_angular_speed"),
        max_wheel_speed_rad_s=number("max_wheel_speed"),
        max_linear_accel_m_s2=number("max_linear_accel"),
        max_angular_accel_rad_s2=number("max_angular_accel"),
        latency_s=number("latency"),
        control_rate_hz=rate,
    )
    heading = str(values["heading"])
    trajectory = make_trajectory(
        str(values["trajectory"]),
        heading=heading,
        yaw_rad=number("heading_yaw"),
        laps=int(number("laps")),
        peak_speed_m_s=number("peak_speed"),
        lemniscate_a_m=number("lemniscate_a"),
        lemniscate_b_m=number("lemniscate_b"),
        circle_radius_m=number("circle_radius"),
        clockwise=bool(values["circle_clockwise"]),
        square_side_m=number("square_side"),
        accel_m_s2=number("square_accel"),
        turn_rate_rad_s=number("turn_rate"),
        ramp_s=number("ramp_time"),
        limits=reference_limits(config, margin=number("reference_wheel_margin")),
        fit_to_limits=bool(values["fit_to_limits"]),
    )
    return TrackerSettings(
        trajectory=trajectory,
        heading=heading,
        controller=config,
        start_delay_s=number("start_delay"),
        first_odom_timeout_s=number("first_odom_timeout"),
        odom_timeout_s=number("odom_timeout"),
        on_resume=ResumePolicy(str(values["on_odometry_resume"])),
        relative_to_start=bool(values["relative_to_start_pose"]),
        odom_topic=str(values["odom_topic"]),
    )


def reference_limits(config: TrackerConfig, *, margin: float = 0.85) -> TrajectoryLimits:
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
        stamp_s: Stamp for the command and the reference, s (node clock / odometry stamp).
        reference: The reference at the pose's time while running, else None.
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


class TrackerCore:
    """State machine of a tracking run.

    Args:
        settings: Trajectory, controller and timing settings.
        now_s: Clock time at construction, s (starts the bounded wait for odometry).
    """

    def __init__(self, settings: TrackerSettings, *, now_s: float) -> None:
        self.settings = settings
        self.trajectory = settings.trajectory
        self.state = TrackerState.WAITING
        self._created_s = now_s
        self._controller: TrackingController | None = None
        self._start_s: float | None = None  # clock time of trajectory time 0
        self._pose: Pose2D | None = None
        self._pose_stamp_s = 0.0
        self._pose_received_s = 0.0
        self._stalled_since_s: float | None = None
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
            "heading": self.settings.heading,
            "mean_error_m": self.mean_error_m,
            "max_error_m": self._errors_max,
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
            self._start_s = stamp_s + self.settings.start_delay_s
            if self.settings.relative_to_start:
                self.trajectory = Transformed.starting_at(self.settings.trajectory, pose)
            self._controller = TrackingController(self.trajectory, self.settings.controller)
        if self._stalled_since_s is not None and self.state is TrackerState.RUNNING:
            gap = now_s - self._stalled_since_s
            if self.settings.on_resume is ResumePolicy.ABORT:
                self.state = TrackerState.ABORTED
                warnings = (f"odometry resumed after a {gap:.2f} s stall: aborting as configured",)
            else:
                assert self._start_s is not None
                self._start_s += gap  # the reference resumes where the robot was stopped
                if self._controller is not None:
                    self._controller.reset()  # the robot is at rest; old commands are stale
                warnings = (f"odometry resumed after a {gap:.2f} s stall: continuing",)
            self._stalled_since_s = None
        self._pose = pose
        self._pose_stamp_s = stamp_s
        self._pose_received_s = now_s
        return warnings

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
            if now_s - self._created_s <= self.settings.first_odom_timeout_s:
                return None
            self.state = TrackerState.ABORTED
            self._final_sent = True
            why = (
                f"no odometry on {self.settings.odom_topic} within "
                f"{self.settings.first_odom_timeout_s:g} s: aborting"
            )
            return TrackerStep(None, now_s, None, warnings=(why,), status_changed=True)
        age = now_s - self._pose_received_s
        if self.state is not TrackerState.RUNNING or age <= self.settings.odom_timeout_s:
            return None
        assert self._controller is not None
        warnings: tuple[str, ...] = ()
        if self._stalled_since_s is None:
            # The stall began when the odometry had been missing for odom_timeout, not when
            # this watchdog noticed: on sim time across a dead link the clock stops with the
            # odometry and jumps ahead when both come back.
            self._stalled_since_s = self._pose_received_s + self.settings.odom_timeout_s
            if self._start_s is not None:  # the reference will resume from here
                since = self._stalled_since_s - self._start_s
                self._t_s = min(max(0.0, since), self.trajectory.duration_s)
            warnings = (
                f"no odometry on {self.settings.odom_topic} for {age:.2f} s "
                f"(> {self.settings.odom_timeout_s:g} s): robot stopped",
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
                f"started '{self.trajectory.name}' ({self.settings.heading} heading, "
                f"{lap_count(self.trajectory)} lap(s), {self.trajectory.duration_s:.2f} s)",
            )
        self._t_s = min(t, self.trajectory.duration_s)
        if t >= self.trajectory.duration_s:
            self.state = TrackerState.DONE
            return self._final(now_s)
        pose_t = self._pose_stamp_s - self._start_s
        out = self._controller.command(t, self._pose, pose_time_s=pose_t)
        if self._last_counted_stamp != self._pose_stamp_s and pose_t >= 0.0:
            self._last_counted_stamp = self._pose_stamp_s
            self._errors_sum += out.position_error_m
            self._errors_n += 1
            self._errors_max = max(self._errors_max, out.position_error_m)
        return TrackerStep(
            out.twist, now_s, out.reference, messages=messages, status_changed=bool(messages)
        )

    def _final(self, now_s: float) -> TrackerStep:
        if self._final_sent:
            return TrackerStep(None, now_s, None)
        self._final_sent = True
        if self.state is TrackerState.DONE:
            line = (
                f"done '{self.trajectory.name}' after {self._t_s:.2f} s: position error mean "
                f"{1e3 * self.mean_error_m:.3f} mm, max {1e3 * self._errors_max:.3f} mm "
                f"over {self._errors_n} odometry samples"
            )
            return TrackerStep(np.zeros(3), now_s, None, messages=(line,), status_changed=True)
        line = f"aborted '{self.trajectory.name}' at t = {self._t_s:.2f} s: robot stopped"
        return TrackerStep(np.zeros(3), now_s, None, warnings=(line,), status_changed=True)


def isfinite_pose(pose: Pose2D) -> bool:
    """True when every component of the pose is finite."""
    return all(math.isfinite(v) for v in pose)
