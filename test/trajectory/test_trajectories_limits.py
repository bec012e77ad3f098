"""Trajectory limits: an infeasible reference is refused (where, by how much) or slowed to fit."""

from __future__ import annotations

import numpy as np
import pytest

from mecanum_kinematics import MecanumGeometry
from mecanum_trajectory.errors import InfeasibleTrajectoryError
from mecanum_trajectory.trajectories import (
    Lemniscate,
    TrajectoryLimits,
    check_feasibility,
    make_trajectory,
)

GEOMETRY = MecanumGeometry(0.04, 0.10, 0.12)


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
