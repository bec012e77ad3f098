"""Planar pose types: the pose itself and the exact arc step of a constant body twist."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


class Pose2D(NamedTuple):
    """Planar pose: position in m, heading in rad. Unpacks as ``x, y, yaw = pose``."""

    x: float
    y: float
    yaw: float

    def as_array(self) -> FloatArray:
        """``(x, y, yaw)`` as a float array."""
        return np.array([self.x, self.y, self.yaw])


def arc_coefficients(dyaw_rad: float) -> tuple[float, float]:
    """``(sin(a)/a, (1 - cos(a))/a)`` for the heading change ``a`` of one step (series near 0)."""
    if abs(dyaw_rad) < 1e-6:
        # Series of sin(a)/a and (1 - cos(a))/a, exact to rounding for |a| < 1e-6.
        return 1.0 - dyaw_rad * dyaw_rad / 6.0, dyaw_rad / 2.0
    return math.sin(dyaw_rad) / dyaw_rad, (1.0 - math.cos(dyaw_rad)) / dyaw_rad


def arc_displacement(delta_body: ArrayLike, yaw_rad: float) -> FloatArray:
    """World-frame displacement of a constant body twist integrated over one step.

    A constant twist traces a circular arc, so this is exact for any step length (an Euler
    step is not: a robot driving a circle at a low rate would not close it).

    Args:
        delta_body: Body-frame increment ``(dx, dy, dyaw)`` over the step (twist * dt), m, m, rad.
        yaw_rad: Heading at the start of the step, rad.

    Returns:
        ``(dx, dy, dyaw)`` in the world frame.
    """
    dx, dy, dyaw = np.asarray(delta_body, dtype=np.float64).reshape(3).tolist()
    return np.array(arc_displacement_of(dx, dy, dyaw, yaw_rad))


def arc_displacement_of(
    dx_m: float, dy_m: float, dyaw_rad: float, yaw_rad: float
) -> tuple[float, float, float]:
    """:func:`arc_displacement` of one step given as floats (no arrays: one sample at a time)."""
    s_over, c_over = arc_coefficients(dyaw_rad)
    local_x = s_over * dx_m - c_over * dy_m
    local_y = c_over * dx_m + s_over * dy_m
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return (c * local_x - s * local_y, s * local_x + c * local_y, dyaw_rad)
