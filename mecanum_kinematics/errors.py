"""The suite's exception tree: one root, one subclass per concern.

Every package raises a subclass of :class:`MecanumError`, so a command-line entry point can catch
the root once and print a one-line message. Errors about bad values also derive from
:class:`ValueError`, so callers that only know Python's conventions still catch them.
"""

from __future__ import annotations


class MecanumError(Exception):
    """Root of every error raised on purpose by this suite."""


class GeometryError(MecanumError, ValueError):
    """A robot geometry value is missing, non-finite or out of range."""


class ParameterError(MecanumError, ValueError):
    """A node or configuration parameter has the wrong type or is out of its allowed range."""
