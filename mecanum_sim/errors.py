"""Errors of the simulator."""

from __future__ import annotations

from mecanum_description.errors import MecanumError


class SimError(MecanumError):
    """The MuJoCo model cannot be built or loaded; the message names the file and the cause."""


class SimValueError(SimError, ValueError):
    """A bad argument to the simulator (wrong shape, not finite, negative duration)."""
