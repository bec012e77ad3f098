"""Errors raised by :mod:`mecanum_trajectory`; all derive from the suite's :class:`MecanumError`."""

from __future__ import annotations

from mecanum_description.errors import MecanumError


class TrajectoryError(MecanumError, ValueError):
    """A trajectory's parameters are invalid (non-positive size, too short, not closed, ...)."""


class InfeasibleTrajectoryError(TrajectoryError):
    """A trajectory exceeds a speed, acceleration or wheel-speed limit somewhere."""


class WaypointFileError(TrajectoryError):
    """A waypoint file is missing, unreadable, or has a missing column or a non-number."""


class ControllerError(MecanumError, ValueError):
    """A tracking controller setting is out of range."""
