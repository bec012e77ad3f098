"""Limits a reference must respect, the feasibility check and the uniform slow-down that fits.

:func:`apply_limits` is what every trajectory calls at the end of its construction: an
infeasible reference is rejected with a message naming the limit, the time and the excess, or
(``fit_to_limits=True``) slowed down uniformly until it fits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mecanum_description import DEFAULT_ROBOT
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_trajectory.errors import InfeasibleTrajectoryError, TrajectoryError
from mecanum_trajectory.trajectories.base import FloatArray, Trajectory


@dataclass(frozen=True)
class TrajectoryLimits:
    """Limits a reference must respect to be followable (defaults: the thesis's Table I).

    Attributes:
        max_linear_speed_m_s: Largest |(x_dot, y_dot)|.
        max_angular_speed_rad_s: Largest |yaw_dot|.
        max_linear_accel_m_s2: Largest |(x_ddot, y_ddot)|.
        max_angular_accel_rad_s2: Largest |yaw_ddot|.
        max_wheel_speed_rad_s: Largest |wheel speed| (checked only with ``geometry``).
        geometry: Robot geometry for the wheel-speed check, or None to skip it.
    """

    max_linear_speed_m_s: float = DEFAULT_ROBOT.limits.max_linear_speed_m_s
    max_angular_speed_rad_s: float = DEFAULT_ROBOT.limits.max_angular_speed_rad_s
    max_linear_accel_m_s2: float = 1.0
    max_angular_accel_rad_s2: float = 6.0
    max_wheel_speed_rad_s: float = DEFAULT_ROBOT.servo.velocity_limit_rad_s
    geometry: MecanumGeometry | None = None

    def __post_init__(self) -> None:
        for name in (
            "max_linear_speed_m_s",
            "max_angular_speed_rad_s",
            "max_linear_accel_m_s2",
            "max_angular_accel_rad_s2",
            "max_wheel_speed_rad_s",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0.0):  # also rejects NaN
                msg = f"TrajectoryLimits.{name} must be a number > 0, got {value!r}"
                raise TrajectoryError(msg)


@dataclass(frozen=True)
class LimitViolation:
    """The worst excess of one limit along a trajectory.

    Attributes:
        limit: Which limit (e.g. ``"linear speed"``).
        t_s: Time of the worst excess, s.
        value: The trajectory's value there.
        limit_value: The limit.
        unit: Unit of both.
        is_speed: True for a speed-type limit (scales as 1/k when slowed by k), False for an
            acceleration (scales as 1/k^2).
    """

    limit: str
    t_s: float
    value: float
    limit_value: float
    unit: str
    is_speed: bool

    @property
    def ratio(self) -> float:
        """Value / limit (> 1 for a violation)."""
        return self.value / self.limit_value

    @property
    def message(self) -> str:
        """One line: which limit, where and by how much."""
        return (
            f"{self.limit} {self.value:.4g} {self.unit} at t = {self.t_s:.3f} s exceeds the "
            f"limit {self.limit_value:.4g} {self.unit} by {100.0 * (self.ratio - 1.0):.1f} %"
        )


def check_feasibility(
    trajectory: Trajectory, limits: TrajectoryLimits, *, step_s: float = 0.005
) -> list[LimitViolation]:
    """Every limit the trajectory exceeds, each with its worst point.

    Args:
        trajectory: The reference to check.
        limits: The limits.
        step_s: Sampling step, s (the analytic curves are smooth; 5 ms resolves every peak).

    Returns:
        One :class:`LimitViolation` per exceeded limit; empty when the reference is feasible.
    """
    s = trajectory.path(step_s=step_s)
    checks: list[tuple[str, FloatArray, float, str, bool]] = [
        ("linear speed", np.hypot(s.velocity[:, 0], s.velocity[:, 1]),
         limits.max_linear_speed_m_s, "m/s", True),
        ("angular speed", np.abs(s.velocity[:, 2]), limits.max_angular_speed_rad_s, "rad/s", True),
        ("linear acceleration", np.hypot(s.acceleration[:, 0], s.acceleration[:, 1]),
         limits.max_linear_accel_m_s2, "m/s^2", False),
        ("angular acceleration", np.abs(s.acceleration[:, 2]),
         limits.max_angular_accel_rad_s2, "rad/s^2", False),
    ]  # fmt: skip
    if limits.geometry is not None:
        wheels = limits.geometry.wheel_speeds_from_twist(s.body_twist)
        checks.append(
            ("wheel speed", np.max(np.abs(wheels), axis=1), limits.max_wheel_speed_rad_s,
             "rad/s", True)
        )  # fmt: skip
    out: list[LimitViolation] = []
    for name, values, limit, unit, is_speed in checks:
        i = int(np.argmax(values))
        # A relative tolerance so that a curve designed to touch a limit is not rejected.
        if values[i] > limit * (1.0 + 1e-9):
            out.append(
                LimitViolation(name, float(s.t_s[i]), float(values[i]), limit, unit, is_speed)
            )
    return out


def apply_limits(
    trajectory: Trajectory, limits: TrajectoryLimits | None, *, fit_to_limits: bool
) -> None:
    """Check a trajectory against limits (at the end of its ``__init__``): reject, or fit.

    Args:
        trajectory: The reference; slowed down in place when it does not fit.
        limits: The limits; None: no check.
        fit_to_limits: Slow down uniformly to fit instead of raising.

    Raises:
        InfeasibleTrajectoryError: The reference exceeds a limit and ``fit_to_limits`` is false.
    """
    if limits is None:
        return
    violations = check_feasibility(trajectory, limits)
    if not violations:
        return
    if not fit_to_limits:
        worst = max(violations, key=lambda v: v.ratio)
        others = "; ".join(v.message for v in violations if v is not worst)
        msg = (
            f"trajectory '{trajectory.name}' cannot be followed within the limits: "
            f"{worst.message}"
            + (f" (also: {others})" if others else "")
            + "; slow it down or pass fit_to_limits=True"
        )
        raise InfeasibleTrajectoryError(msg)
    factor = max(v.ratio if v.is_speed else math.sqrt(v.ratio) for v in violations)
    # A hair over the exact factor so that rounding cannot leave a sample on the limit.
    trajectory.scale_time(factor * 1.001)
    left = check_feasibility(trajectory, limits)
    if left:  # pragma: no cover (uniform slow-down always fits speed and accel limits)
        msg = f"trajectory '{trajectory.name}': could not fit the limits: {left[0].message}"
        raise InfeasibleTrajectoryError(msg)
