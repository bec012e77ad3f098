"""The suite's exception tree: one root here, one error module per package.

Every package raises subclasses of :class:`MecanumError` (``mecanum_kinematics.errors``,
``mecanum_sim.errors``, ...), so a command-line entry point catches the root once and prints a
one-line message. This module sits at the bottom of the package graph so every package can
import it.

The rule (docs/contributing.md): a **package error** (a ``MecanumError`` subclass) reports bad
data or a bad environment that a user can fix: a robot YAML field, a parameter, a bag, a serial
port. A bare ``ValueError`` reports a programming error by the caller (a negative array length, a
wrong shape) and is never caught on purpose. Errors about bad values also derive from
``ValueError`` so that callers that only know Python's conventions still catch them.
"""

from __future__ import annotations


class MecanumError(Exception):
    """Root of every error raised on purpose by this suite."""


class DescriptionError(MecanumError):
    """The robot description (robot YAML, xacro, URDF) is missing or inconsistent."""


class RobotConfigError(DescriptionError, ValueError):
    """The robot YAML is missing, unreadable, or has a missing or bad field."""


class UrdfError(DescriptionError, ValueError):
    """A URDF or xacro file cannot be read or expanded."""
