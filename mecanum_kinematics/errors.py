"""Errors raised by :mod:`mecanum_kinematics`; the root is in :mod:`mecanum_description.errors`.

See :mod:`mecanum_description.errors` for when a function raises a package error and when a plain
``ValueError``.
"""

from __future__ import annotations

from mecanum_description.errors import MecanumError


class KinematicsError(MecanumError):
    """Root of this package's errors."""


class GeometryError(KinematicsError, ValueError):
    """A robot geometry value is missing, non-finite or out of range."""


class ParameterError(KinematicsError, ValueError):
    """A node or configuration parameter has the wrong type or is out of its allowed range."""
