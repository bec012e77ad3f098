"""The tracker's state machine without ROS: wait, start, run, stall, resume, finish."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from mecanum_kinematics import ParameterError, Pose2D
from mecanum_trajectory.errors import TrajectoryError
from mecanum_trajectory.tracker import ResumePolicy, TrackerCore, TrackerParams, TrackerState


def settings(**overrides):
    values = {"trajectory": "circle", "circle_radius": 0.1, "ramp_time": 0.5, "start_delay": 0.5}
    values.update(overrides)
    return TrackerParams.from_values(values)


def test_waits_then_runs_then_finishes_with_zero_and_metrics():
    core = TrackerCore(settings(), now_s=100.0)
    assert core.step(100.1).twist is None  # no odometry: nothing is commanded
    assert core.status()["state"] == "waiting"
    core.on_odometry(Pose2D(0, 0, 0), stamp_s=101.0, now_s=101.0)
    assert np.all(core.step(101.2).twist == 0.0)  # within the start delay: hold still
    started = None
    t = 101.5
    dt = 0.02
    messages = []
    while not core.finished and t < 120.0:
        core.on_odometry(Pose2D(0, 0, 0), stamp_s=t, now_s=t)
        step = core.step(t)
        messages += step.messages
        if started is None and core.state is TrackerState.RUNNING:
            started = t
            assert step.status_changed
        t += dt
    status = json.loads(core.status_json())
    assert status["state"] == "done" and status["progress"] == 1.0 and status["laps"] == 1
    assert status["trajectory"] == "circle" and status["heading"] == "fixed"
    assert status["max_error_m"] > 0.0  # a robot that never moved strays from the circle
    assert any(m.startswith("done 'circle'") and "mean" in m for m in messages)
    assert core.step(t).twist is None  # the final zero is sent once


def test_first_odometry_wait_is_bounded():
    core = TrackerCore(settings(first_odom_timeout=2.0), now_s=0.0)
    assert core.step(1.9).twist is None and core.state is TrackerState.WAITING
    step = core.step(2.1)
    assert core.state is TrackerState.ABORTED
    assert "no odometry on odom within 2 s" in step.warnings[0]


@pytest.mark.parametrize("policy", [ResumePolicy.CONTINUE, ResumePolicy.ABORT])
def test_stall_stops_robot_and_resume_follows_policy(policy):
    s = replace(settings(start_delay=0.0), on_odometry_resume=policy.value)
    core = TrackerCore(s, now_s=0.0)
    core.on_odometry(Pose2D(0, 0, 0), stamp_s=0.0, now_s=0.0)
    for k in range(50):
        core.on_odometry(Pose2D(0, 0, 0), stamp_s=k * 0.02, now_s=k * 0.02)
        core.step(k * 0.02)
    assert core.state is TrackerState.RUNNING
    stalled = core.step(0.98 + 0.6)  # 0.6 s without odometry > odom_timeout 0.5 s
    t_stopped = core.status()["t_s"]
    # The stall is dated odom_timeout after the last odometry (0.98 + 0.5), not when noticed.
    assert t_stopped == pytest.approx(1.48)
    assert np.all(stalled.twist == 0.0)
    assert "robot stopped" in stalled.warnings[0]
    warnings = core.on_odometry(Pose2D(0, 0, 0), stamp_s=3.0, now_s=3.0)
    assert "stall" in warnings[0]
    step = core.step(3.0)
    if policy is ResumePolicy.ABORT:
        assert core.state is TrackerState.ABORTED and np.all(step.twist == 0.0)
        assert step.status_changed
    else:
        assert core.state is TrackerState.RUNNING
        # The robot never moved: it is nearest the reference where the search begins.
        assert core.status()["t_s"] <= t_stopped
    assert core.status()["stalls"] == 1
    assert core.status()["stalled_s"] == pytest.approx(3.0 - 1.48)


def _follow(
    core: TrackerCore, t0: float, t1: float, *, offset_s: float = 0.0
) -> tuple[float, list[str]]:
    """Feed odometry on the reference (trajectory time + offset_s) from t0 to t1.

    Returns the time reached and the info lines logged.
    """
    t, messages = t0, []
    while t < t1 - 1e-9 and not core.finished:
        x, y, yaw = core.trajectory.sample(max(0.0, t + offset_s)).pose
        core.on_odometry(Pose2D(x, y, yaw), stamp_s=t, now_s=t)
        messages += core.step(t).messages
        t = round(t + 0.02, 9)
    return t, messages


def test_continue_holds_the_reference_and_resumes_from_where_the_robot_is():
    core = TrackerCore(settings(start_delay=0.0, circle_radius=0.2), now_s=0.0)
    _follow(core, 0.0, 2.0)
    # Odometry stops after t = 1.98 s: stall dated 2.48 s (odom_timeout 0.5 s).
    assert np.all(core.step(2.6).twist == 0.0)
    held = core.status()["t_s"]
    assert held == pytest.approx(2.48)
    for t in (3.0, 4.0, 5.0):  # a long stall: the reference does not run on
        core.step(t)
        assert core.status()["t_s"] == pytest.approx(held)
    # The robot coasted on its last command and stopped on the path 0.2 s of reference
    # further on; the run resumes there, not 3.5 s later, nor at the held time.
    x, y, yaw = core.trajectory.sample(held + 0.2).pose
    warnings = core.on_odometry(Pose2D(x, y, yaw), stamp_s=6.0, now_s=6.0)
    assert "continuing from t = 2.68 s" in warnings[0]
    step = core.step(6.0)
    assert core.state is TrackerState.RUNNING
    assert step.reference is not None
    assert np.hypot(*(step.reference.pose[:2] - (x, y))) < 1e-3
    assert core.stalls == 1 and core.stalled_s == pytest.approx(6.0 - 2.48)
    t, messages = _follow(core, 6.02, 30.0, offset_s=-(6.0 - 2.68))
    assert core.state is TrackerState.DONE
    # The stall cost time (3.32 s later than without it), not path.
    assert t == pytest.approx(core.trajectory.duration_s + 6.0 - 2.68, abs=0.05)
    assert core.mean_error_m < 1e-3
    assert "1 stall(s) 3.52 s" in messages[-1]


def test_relative_to_start_pose_moves_the_trajectory():
    core = TrackerCore(settings(relative_to_start_pose=True, start_delay=0.0), now_s=0.0)
    core.on_odometry(Pose2D(2.0, -1.0, 1.0), stamp_s=0.0, now_s=0.0)
    start = core.trajectory.start_pose()
    assert (start.x, start.y, start.yaw) == pytest.approx((2.0, -1.0, 1.0))


def test_bad_trajectory_parameter_fails_at_start_up():
    with pytest.raises(TrajectoryError, match="unknown trajectory 'eight'"):
        TrackerCore(settings(trajectory="eight"), now_s=0.0)
    with pytest.raises(TrajectoryError, match="cannot be followed"):
        TrackerCore(settings(trajectory="circle", peak_speed=0.5, fit_to_limits=False), now_s=0.0)


def test_display_path_is_bounded_for_many_laps():
    core = TrackerCore(settings(laps=500), now_s=0.0)
    path = core.path(0.05)
    assert len(path.t_s) <= 20_001
    lap = core.trajectory.duration_s / 500
    assert path.t_s[-1] >= lap  # at least one whole lap is shown


@pytest.mark.parametrize("controller", ["feedback", "mpc"])
def test_status_reports_the_control_law_and_its_figures(controller):
    # No wall-clock limit on a solve: this machine's load must not decide the test.
    values = {"start_delay": 0.0, "controller": controller, "mpc_time_limit": 0.0}
    core = TrackerCore(settings(**values), now_s=0.0)
    assert core.status()["controller"] == controller
    assert core.status()["controller_solve_p99_s"] is None  # nothing solved yet
    for k in range(30):
        core.on_odometry(Pose2D(0, 0, 0), stamp_s=k * 0.02, now_s=k * 0.02)
        step = core.step(k * 0.02, fresh_odometry=True)
        assert step.twist is not None
    status = core.status()
    assert status["controller_steps"] == 30
    assert 0.0 < status["controller_solve_p50_s"] <= status["controller_solve_p99_s"]
    assert status["controller_fallbacks"] == 0
    assert json.loads(core.status_json())["controller"] == controller


def test_an_unknown_controller_is_refused():
    with pytest.raises(ParameterError, match="controller"):
        settings(controller="pid")


def test_a_stall_no_watchdog_saw_is_held_and_resumed_too():
    # On sim time across a dead link the clock stops with the odometry; when both come back
    # the odometry may come before any watchdog call: the stall is still dated and held.
    core = TrackerCore(settings(start_delay=0.0, circle_radius=0.2), now_s=0.0)
    _follow(core, 0.0, 2.0)
    x, y, yaw = core.trajectory.sample(2.48).pose
    warnings = core.on_odometry(Pose2D(x, y, yaw), stamp_s=4.0, now_s=4.0)
    assert "stall: continuing from t = 2.48 s" in warnings[0]
    assert core.stalls == 1 and core.stalled_s == pytest.approx(4.0 - 2.48)
