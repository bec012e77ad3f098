"""Planar frame rotations between the world frame and the robot's body frame (thesis eqs 1-5)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def wrap_angle(angle_rad: ArrayLike) -> FloatArray:
    """Wrap angles to [-pi, pi)."""
    a = np.asarray(angle_rad, dtype=np.float64)
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def wrap_angle_of(angle_rad: float) -> float:
    """:func:`wrap_angle` of one float (the same formula; Python's % is numpy's on floats)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def world_from_body(velocity_body: ArrayLike, yaw_rad: ArrayLike) -> FloatArray:
    """Rotate body-frame velocities ``(vx, vy, wz)`` into the world frame (eqs 1-4).

    Args:
        velocity_body: ``(vx, vy, wz)`` in the body frame; shape (3,) or (N, 3).
        yaw_rad: Heading of the body in the world, rad; scalar or shape (N,).

    Returns:
        ``(x_dot, y_dot, yaw_dot)`` in the world frame, same shape as ``velocity_body``.
    """
    v = np.asarray(velocity_body, dtype=np.float64)
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    out = np.empty(np.broadcast_shapes(v.shape, (*np.shape(c), 3)))
    out[..., 0] = c * v[..., 0] - s * v[..., 1]
    out[..., 1] = s * v[..., 0] + c * v[..., 1]
    out[..., 2] = v[..., 2]
    return out


def body_from_world(velocity_world: ArrayLike, yaw_rad: ArrayLike) -> FloatArray:
    """Rotate world-frame velocities into the body frame: the transpose rotation (eq 5)."""
    return world_from_body(velocity_world, -np.asarray(yaw_rad, dtype=np.float64))


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Heading (rotation about z) of a quaternion, rad."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
