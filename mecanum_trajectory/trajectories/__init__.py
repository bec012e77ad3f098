"""Reference trajectories: desired pose, velocity and acceleration at any time, analytically.

One module per concern:

* :mod:`~mecanum_trajectory.trajectories.base`: :class:`TrajectorySample`, :class:`HeadingMode`,
  the abstract :class:`Trajectory` (``sample(t)`` for a time or an array of times; ``sample_at(t)``
  for one time in plain floats, a :class:`PointSample`);
* :mod:`~mecanum_trajectory.trajectories.limits`: :class:`TrajectoryLimits`,
  :func:`check_feasibility`, and the uniform slow-down that fits a reference to them;
* :mod:`~mecanum_trajectory.trajectories.shapes`: the thesis's :class:`Lemniscate` (eqs 19-22)
  and :class:`Circle` (eqs 23-26), and a stop-and-go :class:`Square`;
* :mod:`~mecanum_trajectory.trajectories.waypoints`: :class:`Waypoints`, a clamped cubic spline
  in time through points read from CSV or YAML;
* :mod:`~mecanum_trajectory.trajectories.composition`: :class:`Laps` (repeat N laps),
  :class:`SoftStart` (ramp the speed up from rest and down to rest without changing the path),
  :class:`Transformed` (moved rigidly);
* :mod:`~mecanum_trajectory.trajectories.factory`: :func:`make_trajectory` builds the thesis's
  benchmark set from a name or a file path.

Every name is importable from this package, e.g. ``from mecanum_trajectory.trajectories import
make_trajectory``.
"""

from __future__ import annotations

from mecanum_trajectory.trajectories.base import (
    CurveTrajectory,
    FloatArray,
    Heading,
    HeadingMode,
    PointSample,
    Trajectory,
    TrajectorySample,
    YawFunction,
)
from mecanum_trajectory.trajectories.composition import Laps, SoftStart, Transformed, lap_count
from mecanum_trajectory.trajectories.factory import TRAJECTORY_NAMES, make_trajectory
from mecanum_trajectory.trajectories.limits import (
    LimitViolation,
    TrajectoryLimits,
    apply_limits,
    check_feasibility,
)
from mecanum_trajectory.trajectories.shapes import Circle, Lemniscate, Square
from mecanum_trajectory.trajectories.waypoints import Waypoints

__all__ = [
    "TRAJECTORY_NAMES",
    "Circle",
    "CurveTrajectory",
    "FloatArray",
    "Heading",
    "HeadingMode",
    "Laps",
    "Lemniscate",
    "LimitViolation",
    "PointSample",
    "SoftStart",
    "Square",
    "Trajectory",
    "TrajectoryLimits",
    "TrajectorySample",
    "Transformed",
    "Waypoints",
    "YawFunction",
    "apply_limits",
    "check_feasibility",
    "lap_count",
    "make_trajectory",
]
