"""Errors of the bringup package: recording, bag reading and analysis."""

from __future__ import annotations

from mecanum_description.errors import MecanumError


class BringupError(MecanumError):
    """Root of the errors raised by :mod:`mecanum_bringup`."""


class BagError(BringupError):
    """A bag cannot be read: missing, empty, truncated, corrupt, or without a needed topic."""


class AnalysisError(BringupError, ValueError):
    """A bag can be read but its data cannot be analysed (e.g. no overlap in time)."""


class RecorderError(BringupError):
    """The recorder cannot open or write its bag."""


class RunError(BringupError):
    """A run of the runner cannot start or did not finish (bad option, stuck graph)."""


class RunOptionsError(RunError, ValueError):
    """An option of a run is out of range (laps, real-time factor, storage)."""
