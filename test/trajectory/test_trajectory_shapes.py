"""Trajectories: analytic derivatives, vectorised sampling, limits, laps and waypoint files."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanum_kinematics import MecanumGeometry
from mecanum_kinematics.odometry import Pose2D
from mecanum_trajectory.errors import InfeasibleTrajectoryError, TrajectoryError, WaypointFileError
from mecanum_trajectory.trajectories import (
    Circle,
    HeadingMode,
    Laps,
    Lemniscate,
    Square,
    TrajectoryLimits,
    Transformed,
    Waypoints,
    check_feasibility,
    lap_count,
    make_trajectory,
)

GEOMETRY = MecanumGeometry(0.04, 0.10, 0.12)


def finite_difference_check(trajectory, step_s=1e-3):
    s = trajectory.path(step_s=step_s)
    dt = float(s.t_s[1] - s.t_s[0])
    pose = s.pose.copy()
    pose[:, 2] = np.unwrap(pose[:, 2])
    velocity = np.gradient(pose, dt, axis=0)
    acceleration = np.gradient(s.velocity, dt, axis=0)
    inner = slice(3, -3)
    return (
        np.max(np.abs(velocity[inner] - s.velocity[inner])),
        np.max(np.abs(acceleration[inner] - s.acceleration[inner])),
    )


@pytest.mark.parametrize("name", ["lemniscate", "circle", "square"])
@pytest.mark.parametrize("heading", ["fixed", "tangent"])
def test_velocity_and_acceleration_are_the_derivatives_of_the_pose(name, heading):
    trajectory = make_trajectory(name, heading=heading)
    dv, da = finite_difference_check(trajectory)
    assert dv < 1e-4
    assert da < 5e-3


def test_thesis_defaults_start_at_origin_at_rest_and_peak_at_0_2_m_s():
    for name in ("lemniscate", "circle", "square"):
        trajectory = make_trajectory(name)
        start = trajectory.sample(0.0)
        np.testing.assert_allclose(start.pose[:2], [0.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(start.velocity, 0.0, atol=1e-12)
        path = trajectory.path(step_s=0.005)
        peak = np.max(np.hypot(path.velocity[:, 0], path.velocity[:, 1]))
        assert peak == pytest.approx(0.2, rel=1e-3)
        end = trajectory.end_pose()
        assert math.hypot(end.x, end.y) < 1e-9  # one closed lap


def test_lemniscate_follows_thesis_equations():
    lem = Lemniscate(1.0, 0.5, omega_rad_s=0.3)
    t = np.array([0.0, 1.0, 2.5])
    s = lem.sample(t)
    np.testing.assert_allclose(s.pose[:, 0], np.sin(0.3 * t))
    np.testing.assert_allclose(s.pose[:, 1], 0.5 * np.sin(0.6 * t))
    np.testing.assert_allclose(s.velocity[:, 0], 0.3 * np.cos(0.3 * t))
    np.testing.assert_allclose(s.velocity[:, 1], 2 * 0.5 * 0.3 * np.cos(0.6 * t))
    assert lem.duration_s == pytest.approx(2 * math.pi / 0.3)


def test_circle_thesis_direction_and_radius():
    circle = Circle(0.5, omega_rad_s=0.4, center_xy_m=(1.0, 2.0))
    s = circle.path(step_s=0.01)
    radius = np.hypot(s.pose[:, 0] - 1.0, s.pose[:, 1] - 2.0)
    np.testing.assert_allclose(radius, 0.5)
    np.testing.assert_allclose(s.pose[0, :2], [1.0, 2.5])  # x = X0 + a sin 0, y = Y0 + a cos 0
    assert s.velocity[0, 0] > 0  # clockwise from the top
    tangent = Circle(0.5, omega_rad_s=0.4, heading=HeadingMode.TANGENT).sample(1.0)
    assert tangent.velocity[2] == pytest.approx(-0.4)  # clockwise: turning right at w


def test_sampling_is_vectorised_and_holds_outside():
    trajectory = make_trajectory("square", heading="tangent")
    grid = np.linspace(-1.0, trajectory.duration_s + 1.0, 12).reshape(3, 4)
    s = trajectory.sample(grid)
    assert s.pose.shape == (3, 4, 3)
    for i in range(3):
        for j in range(4):
            one = trajectory.sample(grid[i, j])
            np.testing.assert_allclose(one.pose, s.pose[i, j])
    before, after = trajectory.sample(-5.0), trajectory.sample(trajectory.duration_s + 5.0)
    np.testing.assert_allclose(before.velocity, 0.0)
    np.testing.assert_allclose(after.velocity, 0.0)
    with pytest.raises(ValueError, match="finite"):
        trajectory.sample(float("nan"))


def test_square_tangent_turns_on_the_spot_within_turn_rate():
    square = Square(1.0, heading=HeadingMode.TANGENT, turn_rate_rad_s=0.8)
    s = square.path(step_s=0.01)
    turning = np.abs(s.velocity[:, 2]) > 1e-9
    assert np.any(turning)
    np.testing.assert_allclose(s.velocity[turning, :2], 0.0, atol=1e-12)  # on the spot
    assert np.max(np.abs(s.velocity[:, 2])) == pytest.approx(0.8, rel=1e-3)
    moving = np.hypot(s.velocity[:, 0], s.velocity[:, 1]) > 1e-6
    direction = np.arctan2(s.velocity[moving, 1], s.velocity[moving, 0])
    np.testing.assert_allclose(np.cos(direction - s.pose[moving, 2]), 1.0, atol=1e-9)
    corners = {(round(x, 6), round(y, 6)) for x, y in s.pose[:, :2]}
    assert {(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)} <= corners


def test_infeasible_trajectory_names_limit_time_and_excess():
    limits = TrajectoryLimits(geometry=GEOMETRY, max_wheel_speed_rad_s=5.0)
    with pytest.raises(InfeasibleTrajectoryError) as info:
        make_trajectory("circle", limits=limits)
    text = str(info.value)
    assert "wheel speed" in text and "at t = " in text and "exceeds the limit 5 rad/s by" in text
    fitted = make_trajectory("circle", limits=limits, fit_to_limits=True)
    assert fitted.time_scale > 1.0
    assert check_feasibility(fitted, limits) == []
    wheels = GEOMETRY.wheel_speeds_from_twist(fitted.path(step_s=0.01).body_twist)
    assert np.max(np.abs(wheels)) <= 5.0


def test_speed_violation_reports_speed_and_fit_scales_time():
    fast = Lemniscate(1.0, 0.5, peak_speed_m_s=0.3)
    limits = TrajectoryLimits(max_linear_speed_m_s=0.22)
    (violation,) = [v for v in check_feasibility(fast, limits) if v.limit == "linear speed"]
    assert violation.value == pytest.approx(0.3, rel=1e-3)
    assert violation.t_s == pytest.approx(0.0, abs=0.01)
    slow = Lemniscate(1.0, 0.5, peak_speed_m_s=0.3, limits=limits, fit_to_limits=True)
    assert slow.duration_s == pytest.approx(fast.duration_s * 0.3 / 0.22, rel=1e-2)


def test_laps_repeat_and_refuse_open_paths(tmp_path):
    one = make_trajectory("circle", ramp_s=0.0)
    three = make_trajectory("circle", laps=3, ramp_s=0.0)
    assert lap_count(three) == 3
    assert three.duration_s == pytest.approx(3 * one.duration_s)
    t = 0.37 * one.duration_s
    np.testing.assert_allclose(three.sample(t + 2 * one.duration_s).pose, one.sample(t).pose)
    open_path = Waypoints([[0, 0], [1, 0], [1, 1]])
    with pytest.raises(TrajectoryError, match="does not end where it starts"):
        Laps(open_path, 2)


def test_transformed_starts_at_the_given_pose():
    moved = Transformed.starting_at(
        make_trajectory("lemniscate", heading="tangent"), Pose2D(1, 2, 0.5)
    )
    start = moved.start_pose()
    assert (start.x, start.y, start.yaw) == pytest.approx((1, 2, 0.5))


def test_waypoints_from_csv_pass_through_points_smoothly(tmp_path):
    file = tmp_path / "route.csv"
    file.write_text("x,y,t\n0,0,0\n1,0,8\n1,1,16\n0,1,24\n")
    trajectory = make_trajectory(str(file))
    assert trajectory.name == "route.csv"
    np.testing.assert_allclose(
        trajectory.sample([0, 8, 16, 24]).pose[:, :2], [[0, 0], [1, 0], [1, 1], [0, 1]], atol=1e-12
    )
    np.testing.assert_allclose(trajectory.sample(0.0).velocity, 0.0, atol=1e-12)
    dv, da = finite_difference_check(trajectory)
    assert dv < 1e-4 and da < 1e-3


def test_waypoints_from_yaml_with_yaw_and_derived_times(tmp_path):
    file = tmp_path / "route.yaml"
    file.write_text(
        "waypoints:\n  - {x: 0, y: 0, yaw: 0}\n  - {x: 1, y: 0, yaw: 1.0}\n"
        "  - {x: 2, y: 1, yaw: 0.5}\n"
    )
    trajectory = make_trajectory(str(file), fit_to_limits=True)
    s = trajectory.sample(trajectory.duration_s)
    assert s.pose == pytest.approx([2.0, 1.0, 0.5])


@pytest.mark.parametrize(
    ("text", "suffix", "pattern"),
    [
        ("x,z\n0,0\n1,1\n", ".csv", r"missing column\(s\) y"),
        ("x,y\n0,0\n1,abc\n", ".csv", r"row 3: column 'y' is not a number: 'abc'"),
        ("- {x: 0, y: 0}\n- {x: 1}\n", ".yaml", r"waypoint 2: column 'y' is not a number"),
        ("x,y\n0,0\n", ".csv", "need at least 2 waypoints"),
    ],
)
def test_waypoint_file_errors_name_file_and_row(tmp_path, text, suffix, pattern):
    file = tmp_path / f"bad{suffix}"
    file.write_text(text)
    with pytest.raises(WaypointFileError, match=pattern) as info:
        make_trajectory(str(file))
    assert str(file) in str(info.value)
    assert "\n" not in str(info.value)


def test_unknown_names_are_refused():
    with pytest.raises(TrajectoryError, match="unknown trajectory 'eight'"):
        make_trajectory("eight")
    with pytest.raises(TrajectoryError, match="unknown heading mode"):
        make_trajectory("circle", heading="sideways")
    with pytest.raises(WaypointFileError, match="cannot read"):
        make_trajectory("/nonexistent/route.csv")


def test_yaw_function_heading():
    circle = Circle(0.5, omega_rad_s=0.4, heading=lambda t: 0.1 * t)
    s = circle.sample(np.array([1.0, 2.0]))
    np.testing.assert_allclose(s.pose[:, 2], [0.1, 0.2])
    np.testing.assert_allclose(s.velocity[:, 2], 0.1, rtol=1e-6)
