"""Waypoint trajectories from CSV and YAML files, and their errors."""

from __future__ import annotations

import numpy as np
import pytest

from mecanum_trajectory.errors import WaypointFileError
from mecanum_trajectory.trajectories import (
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
