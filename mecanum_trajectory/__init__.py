"""Trajectories (pose, velocity, acceleration at t), the tracking controller, error metrics.

Pure numpy; only :mod:`mecanum_trajectory.tracker_node` imports rclpy.

* :mod:`~mecanum_trajectory.trajectories`: ``Lemniscate``, ``Circle``, ``Square``, ``Waypoints``,
  ``Laps``, ``SoftStart``, ``make_trajectory``, feasibility against ``TrajectoryLimits``;
* :mod:`~mecanum_trajectory.controller`: ``ControllerConfig``, ``TrackingController``;
* :mod:`~mecanum_trajectory.metrics`: ``tracking_errors`` -> ``TrackingErrors``;
* :mod:`~mecanum_trajectory.closed_loop`: controller + drive limits + plant without ROS;
* :mod:`~mecanum_trajectory.tracker`: the node's state machine and parameter table.
"""

from __future__ import annotations

from mecanum_trajectory.controller import ControllerConfig, ControlOutput, TrackingController
from mecanum_trajectory.errors import (
    ControllerError,
    InfeasibleTrajectoryError,
    TrajectoryError,
    WaypointFileError,
)
from mecanum_trajectory.metrics import TrackingErrors, distance_to_polyline, tracking_errors
from mecanum_trajectory.trajectories import (
    Circle,
    HeadingMode,
    Laps,
    Lemniscate,
    SoftStart,
    Square,
    Trajectory,
    TrajectoryLimits,
    TrajectorySample,
    Transformed,
    Waypoints,
    check_feasibility,
    make_trajectory,
)

__all__ = [
    "Circle",
    "ControlOutput",
    "ControllerConfig",
    "ControllerError",
    "HeadingMode",
    "InfeasibleTrajectoryError",
    "Laps",
    "Lemniscate",
    "SoftStart",
    "Square",
    "TrackingController",
    "TrackingErrors",
    "Trajectory",
    "TrajectoryError",
    "TrajectoryLimits",
    "TrajectorySample",
    "Transformed",
    "WaypointFileError",
    "Waypoints",
    "check_feasibility",
    "distance_to_polyline",
    "make_trajectory",
    "tracking_errors",
]
