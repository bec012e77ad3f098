"""Trajectory shapes: analytic derivatives, the thesis's equations, sampling, the square's turns."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanum_trajectory.trajectories import (
    Circle,
    HeadingMode,
    Lemniscate,
    Square,
    make_trajectory,
)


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


def test_yaw_function_heading():
    circle = Circle(0.5, omega_rad_s=0.4, heading=lambda t: 0.1 * t)
    s = circle.sample(np.array([1.0, 2.0]))
    np.testing.assert_allclose(s.pose[:, 2], [0.1, 0.2])
    np.testing.assert_allclose(s.velocity[:, 2], 0.1, rtol=1e-6)
