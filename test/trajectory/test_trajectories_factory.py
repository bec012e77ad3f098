"""make_trajectory: the thesis's defaults and unknown names."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanum_trajectory.errors import TrajectoryError, WaypointFileError
from mecanum_trajectory.trajectories import (
    make_trajectory,
)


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


def test_unknown_names_are_refused():
    with pytest.raises(TrajectoryError, match="unknown trajectory 'eight'"):
        make_trajectory("eight")
    with pytest.raises(TrajectoryError, match="unknown heading mode"):
        make_trajectory("circle", heading="sideways")
    with pytest.raises(WaypointFileError, match="cannot read"):
        make_trajectory("/nonexistent/route.csv")
