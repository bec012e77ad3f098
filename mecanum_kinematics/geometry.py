"""Mecanum wheel geometry and the exact twist <-> wheel-speed maps.

Conventions (REP-103): body frame x forward, y left, z up; twist ``(vx, vy, wz)`` in m/s, m/s,
rad/s; wheel order FL, FR, RL, RR (the thesis's wheels 1..4); a positive wheel speed rolls the
robot forward. Rollers in the standard "X" arrangement (seen from above, the rollers touching the
floor form an X), which gives

    FL = (vx - vy - L wz) / R      FR = (vx + vy + L wz) / R
    RL = (vx + vy - L wz) / R      RR = (vx - vy + L wz) / R

with ``L = lx + ly``. This is the thesis's eqs 6-10. The inverse is the exact least-squares
(Moore-Penrose) inverse of that 4x3 Jacobian; the thesis's eqs 11-14 are not an inverse at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_kinematics.errors import GeometryError

if TYPE_CHECKING:
    pass

FloatArray = NDArray[np.float64]

WHEEL_NAMES: tuple[str, str, str, str] = ("fl", "fr", "rl", "rr")
"""Wheel order used by every array of four wheel values in this suite."""

# Signs of (vx, vy, L*wz) for each wheel, in WHEEL_NAMES order.
_WHEEL_SIGNS = np.array(
    [
        [1.0, -1.0, -1.0],
        [1.0, 1.0, 1.0],
        [1.0, 1.0, -1.0],
        [1.0, -1.0, 1.0],
    ]
)


@dataclass(frozen=True)
class MecanumGeometry:
    """Geometry of a four-wheel Mecanum base.

    Attributes:
        wheel_radius: Rolling radius of each wheel, m.
        lx: Half wheelbase: distance from the centre to the front axle along x, m.
        ly: Half track: distance from the centre to a wheel's contact point along y, m.
    """

    wheel_radius: float
    lx: float
    ly: float

    def __post_init__(self) -> None:
        for name in ("wheel_radius", "lx", "ly"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                msg = f"MecanumGeometry.{name} must be a number, got {value!r}"
                raise GeometryError(msg)
            if not math.isfinite(value):
                msg = f"MecanumGeometry.{name} must be finite, got {value!r}"
                raise GeometryError(msg)
            object.__setattr__(self, name, float(value))
        if self.wheel_radius <= 0.0:
            msg = f"MecanumGeometry.wheel_radius must be > 0 m, got {self.wheel_radius!r}"
            raise GeometryError(msg)
        if self.lx < 0.0 or self.ly < 0.0:
            msg = f"MecanumGeometry.lx and ly must be >= 0 m, got lx={self.lx!r}, ly={self.ly!r}"
            raise GeometryError(msg)
        if self.lx + self.ly <= 0.0:
            msg = f"MecanumGeometry.lx + ly must be > 0 m, got {self.lx + self.ly!r}"
            raise GeometryError(msg)

    @property
    def l_sum(self) -> float:
        """``L = lx + ly``, the lever arm of the rotation term, m."""
        return self.lx + self.ly

    @property
    def jacobian(self) -> FloatArray:
        """Wheel speeds from twist: ``w = J @ twist``, shape (4, 3), units 1/m and 1."""
        scale = np.array([1.0, 1.0, self.l_sum]) / self.wheel_radius
        return _WHEEL_SIGNS * scale

    @property
    def inverse_jacobian(self) -> FloatArray:
        """Least-squares twist from wheel speeds: ``twist = J_pinv @ w``, shape (3, 4).

        ``J.T @ J = diag(4, 4, 4 L^2) / R^2``, so the pseudo-inverse is exactly
        ``R/4 * [[1, 1, 1, 1], [-1, 1, 1, -1], [-1/L, 1/L, -1/L, 1/L]]``.
        """
        scale = np.array([1.0, 1.0, 1.0 / self.l_sum]) * self.wheel_radius / 4.0
        return (_WHEEL_SIGNS * scale).T

    def wheel_speeds_from_twist(self, twist: ArrayLike) -> FloatArray:
        """Wheel angular velocities for a body twist (thesis eqs 6-10).

        Args:
            twist: ``(vx, vy, wz)`` in m/s, m/s, rad/s; shape (3,) or (N, 3).

        Returns:
            Wheel speeds in rad/s, order FL, FR, RL, RR; shape (4,) or (N, 4).
        """
        t = _as_stack(twist, 3, "twist")
        return t @ self.jacobian.T

    def twist_from_wheel_speeds(self, wheel_speeds: ArrayLike) -> FloatArray:
        """Body twist that best explains the wheel speeds (exact least-squares inverse).

        Args:
            wheel_speeds: Wheel angular velocities in rad/s, FL, FR, RL, RR; shape (4,) or (N, 4).
                Wheel position increments (rad) give the body displacement the same way.

        Returns:
            ``(vx, vy, wz)`` in m/s, m/s, rad/s; shape (3,) or (N, 3).
        """
        w = _as_stack(wheel_speeds, 4, "wheel_speeds")
        return w @ self.inverse_jacobian.T

    def limit_scale(
        self,
        twist: ArrayLike,
        *,
        max_wheel_speed: float = math.inf,
        max_linear_speed: float = math.inf,
        max_angular_speed: float = math.inf,
    ) -> FloatArray:
        """The one factor in (0, 1] per twist that brings it inside every limit.

        Args:
            twist: Finite ``(vx, vy, wz)``; shape (3,) or (N, 3).
            max_wheel_speed: Largest allowed |wheel speed|, rad/s.
            max_linear_speed: Largest allowed |(vx, vy)|, m/s.
            max_angular_speed: Largest allowed |wz|, rad/s.

        Returns:
            Scale factors, shape () or (N,).

        Raises:
            ValueError: The twist is not finite or a limit is not a positive number.
        """
        for name, limit in (
            ("max_wheel_speed", max_wheel_speed),
            ("max_linear_speed", max_linear_speed),
            ("max_angular_speed", max_angular_speed),
        ):
            if not limit > 0.0:  # also rejects NaN
                msg = f"{name} must be > 0, got {limit!r}"
                raise ValueError(msg)
        t = _as_stack(twist, 3, "twist")
        if not np.all(np.isfinite(t)):
            msg = f"twist must be finite, got {t!r}"
            raise ValueError(msg)
        wheel_peak = np.max(np.abs(self.wheel_speeds_from_twist(t)), axis=-1)
        linear = np.hypot(t[..., 0], t[..., 1])
        angular = np.abs(t[..., 2])
        with np.errstate(divide="ignore", over="ignore"):
            scale = np.minimum.reduce(
                [
                    np.ones_like(linear),
                    max_wheel_speed / wheel_peak,
                    max_linear_speed / linear,
                    max_angular_speed / angular,
                ]
            )
        return np.asarray(scale, dtype=np.float64)

    def limit_twist(
        self,
        twist: ArrayLike,
        *,
        max_wheel_speed: float = math.inf,
        max_linear_speed: float = math.inf,
        max_angular_speed: float = math.inf,
    ) -> FloatArray:
        """Scale the whole twist by one factor so that every limit holds.

        Unlike per-wheel or per-axis clipping, one common factor keeps the direction of motion
        (and the ratio of turning to driving) exactly as commanded; a twist already inside the
        limits comes back unchanged.

        Args:
            twist: Finite ``(vx, vy, wz)``; shape (3,) or (N, 3).
            max_wheel_speed: Largest allowed |wheel speed|, rad/s.
            max_linear_speed: Largest allowed |(vx, vy)|, m/s.
            max_angular_speed: Largest allowed |wz|, rad/s.

        Returns:
            The limited twist, same shape as ``twist``.
        """
        t = _as_stack(twist, 3, "twist")
        scale = self.limit_scale(
            t,
            max_wheel_speed=max_wheel_speed,
            max_linear_speed=max_linear_speed,
            max_angular_speed=max_angular_speed,
        )
        return np.where(np.asarray(scale)[..., None] < 1.0, t * np.asarray(scale)[..., None], t)


def _as_stack(values: ArrayLike, width: int, name: str) -> FloatArray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim not in (1, 2) or array.shape[-1] != width:
        msg = f"{name} must have shape ({width},) or (N, {width}), got {array.shape}"
        raise ValueError(msg)
    return array
