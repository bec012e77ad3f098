"""The scalar sampling path (``Trajectory.sample_at``) agrees with the vectorised one."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from mecanum_kinematics.frames import wrap_angle
from mecanum_kinematics.odometry import Pose2D
from mecanum_trajectory.excitation import Excitation
from mecanum_trajectory.trajectories import (
    Circle,
    HeadingMode,
    Laps,
    Lemniscate,
    SoftStart,
    Square,
    Trajectory,
    Transformed,
    Waypoints,
    make_trajectory,
)


def _slowed(trajectory: Trajectory, factor: float) -> Trajectory:
    trajectory.scale_time(factor)
    return trajectory


TRAJECTORIES = {
    "lemniscate fixed": lambda: make_trajectory("lemniscate"),
    "lemniscate tangent 2 laps": lambda: make_trajectory("lemniscate", heading="tangent", laps=2),
    "circle fixed": lambda: make_trajectory("circle", yaw_rad=0.4),
    "circle tangent ccw": lambda: make_trajectory("circle", heading="tangent", clockwise=False),
    "square fixed": lambda: make_trajectory("square"),
    "square tangent 3 laps": lambda: make_trajectory("square", heading="tangent", laps=3),
    "excitation": lambda: make_trajectory("excitation"),
    "excitation slowed": lambda: _slowed(Excitation(), 1.7),
    "waypoints fixed": lambda: Waypoints([[0, 0], [1, 0.2], [1.5, 1], [0.3, 1.4]]),
    "waypoints tangent": lambda: Waypoints(
        [[0, 0], [1, 0.2], [1.5, 1]], heading=HeadingMode.TANGENT, yaw_rad=-0.3
    ),
    "waypoints with yaw and times": lambda: Waypoints(
        [[0, 0], [1, 0], [1, 1]], yaws_rad=[0.0, 3.0, -2.5], times_s=[1.0, 4.0, 9.0]
    ),
    "yaw function": lambda: Circle(0.5, omega_rad_s=0.4, heading=lambda t: 0.3 * np.sin(t)),
    "square yaw function": lambda: Square(0.5, heading=lambda t: 2.0 * t),
    "transformed soft start": lambda: Transformed.starting_at(
        SoftStart(Laps(Lemniscate(0.8, 0.3, omega_rad_s=0.5), 2), 1.5), Pose2D(1.0, -2.0, 2.8)
    ),
    "slowed tangent curve": lambda: _slowed(
        Lemniscate(omega_rad_s=0.4, heading=HeadingMode.TANGENT), 1.3
    ),
}


@functools.cache
def built(name: str) -> Trajectory:
    return TRAJECTORIES[name]()  # once per module: sampling does not change a trajectory


@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
@given(fraction=st.floats(min_value=-0.05, max_value=1.05))
@example(fraction=0.0)
@example(fraction=0.5)
@example(fraction=1.0)
def test_sample_at_matches_the_vectorised_sample(name, fraction):
    trajectory = built(name)
    t = fraction * trajectory.duration_s
    point = trajectory.sample_at(t)
    vectorised = trajectory.sample(np.array([t]))
    assert point.t_s == t
    for scalar, array in (
        (point.pose, vectorised.pose[0]),
        (point.velocity, vectorised.velocity[0]),
        (point.acceleration, vectorised.acceleration[0]),
    ):
        assert all(isinstance(v, float) for v in scalar)
        np.testing.assert_allclose(scalar[:2], array[:2], rtol=1e-12, atol=1e-12)
    # Yaw within rounding, also where it wraps from pi to -pi.
    assert abs(float(wrap_angle(point.pose[2] - vectorised.pose[0, 2]))) < 1e-12
    np.testing.assert_allclose(point.velocity[2], vectorised.velocity[0, 2], atol=1e-12)
    np.testing.assert_allclose(point.acceleration[2], vectorised.acceleration[0, 2], atol=1e-9)
    np.testing.assert_allclose(point.body_twist, vectorised.body_twist[0], atol=1e-12)


@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
def test_a_scalar_time_takes_the_scalar_path_with_the_same_shapes(name):
    trajectory = built(name)
    t = 0.37 * trajectory.duration_s
    s = trajectory.sample(t)
    assert s.t_s.shape == () and s.pose.shape == s.velocity.shape == (3,)
    np.testing.assert_allclose(s.pose, trajectory.sample(np.array([t])).pose[0], atol=1e-12)
    np.testing.assert_allclose(s.body_twist, trajectory.sample(np.array([t])).body_twist[0])


def test_sample_at_refuses_a_time_that_is_not_finite():
    trajectory = make_trajectory("circle")
    for bad in (math.nan, math.inf):
        with pytest.raises(ValueError, match="finite"):
            trajectory.sample_at(bad)
        with pytest.raises(ValueError, match="finite"):
            trajectory.sample(bad)
