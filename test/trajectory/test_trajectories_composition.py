"""Composed trajectories: laps and rigid moves."""

from __future__ import annotations

import numpy as np
import pytest

from mecanum_kinematics.odometry import Pose2D
from mecanum_trajectory.errors import TrajectoryError
from mecanum_trajectory.trajectories import (
    Laps,
    Transformed,
    Waypoints,
    lap_count,
    make_trajectory,
)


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
