"""The tracking controller: feedforward plus feedback on the world-frame pose error (pure).

Control law, once per control period ``dt`` at trajectory time ``t`` (the time of the pose):

1. *Latency compensation.* A command takes effect ``L = latency_s`` after the pose it answers
   was measured. The controller predicts the pose at ``t + L`` by integrating its own commands
   still in flight along their arcs, and aims the new command at the interval
   ``[t + L, t + L + dt]`` in which it will act. So a steady command latency does not become a
   steady lag behind the reference.
2. *Feedforward plus feedback* (world frame), with ``p_d`` the desired position::

       v = (p_d(t+L+dt) - p_d(t+L)) / dt  +  Kp e  +  Ki integral(e),   e = p_d(t+L) - p_pred
       wz = wrap(yaw_d(t+L+dt) - yaw_d(t+L)) / dt  +  K_yaw wrap(yaw_d(t+L) - yaw_pred)

   The feedforward is the reference's mean velocity over the interval (the secant), which is
   what a held (zero-order-hold) command must be to land on the reference; it equals
   ``p_dot_d`` at the interval's middle to second order.
3. *Into the body frame, exactly:* the body twist is chosen so that, held for ``dt``, it moves
   the robot along its arc by ``v dt`` while turning by ``wz dt`` (the inverse of the odometry's
   arc integration), not merely rotated by the current yaw.
4. *Limits:* the change from the previous command is limited to the acceleration limits (one
   factor for the whole change, so its direction is kept), then the twist is scaled as
   ``MecanumGeometry.limit_twist`` does to the speed and wheel-speed limits (direction
   preserving, as the drive does too). The integral only integrates while no limit is active
   (anti-windup) and is clamped to ``max_integral_speed_m_s``.

A step runs in plain floats (:meth:`Trajectory.sample_at`, ``math``): on 3-vectors numpy's
per-call overhead costs more than the arithmetic, and this runs at every control period.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_description import DEFAULT_ROBOT
from mecanum_kinematics.frames import wrap_angle_of
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.odometry import Pose2D
from mecanum_kinematics.pose import arc_coefficients
from mecanum_trajectory.errors import ControllerError
from mecanum_trajectory.trajectories import Trajectory, TrajectorySample
from mecanum_trajectory.trajectories.base import Vec3

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ControllerConfig:
    """Gains, limits, latency and rate of the tracking controller.

    The default gains were tuned in the lockstep MuJoCo simulation (``bench/tracking.py``).

    Attributes:
        geometry: Robot geometry, for the wheel-speed limit.
        kp_1_s: Position gain Kp, 1/s (error of 1 cm -> 1 cm/s * Kp of correction).
        ki_1_s2: Position integral gain Ki, 1/s^2 (0: off).
        k_yaw_1_s: Heading gain K_yaw, 1/s.
        ki_yaw_1_s2: Heading integral gain, 1/s^2 (0: off).
        max_integral_speed_m_s: Largest correction the integral may add, m/s (and rad/s).
        max_linear_speed_m_s: Largest |(vx, vy)| commanded (thesis V_max).
        max_angular_speed_rad_s: Largest |wz| commanded (thesis W_max).
        max_wheel_speed_rad_s: Largest |wheel speed| commanded.
        max_linear_accel_m_s2: Largest change of (vx, vy) per second.
        max_angular_accel_rad_s2: Largest change of wz per second.
        latency_s: Time from the pose measurement to the command taking effect, s.
        control_rate_hz: Commands per second.
    """

    geometry: MecanumGeometry = field(default_factory=lambda: MecanumGeometry(0.04, 0.10, 0.12))
    kp_1_s: float = 20.0
    ki_1_s2: float = 0.0
    k_yaw_1_s: float = 20.0
    ki_yaw_1_s2: float = 0.0
    max_integral_speed_m_s: float = 0.02
    max_linear_speed_m_s: float = DEFAULT_ROBOT.limits.max_linear_speed_m_s
    max_angular_speed_rad_s: float = DEFAULT_ROBOT.limits.max_angular_speed_rad_s
    max_wheel_speed_rad_s: float = DEFAULT_ROBOT.servo.velocity_limit_rad_s
    max_linear_accel_m_s2: float = 2.0
    max_angular_accel_rad_s2: float = 10.0
    latency_s: float = 0.02
    control_rate_hz: float = 50.0

    def __post_init__(self) -> None:
        nonnegative = ("kp_1_s", "ki_1_s2", "k_yaw_1_s", "ki_yaw_1_s2", "latency_s")
        positive = (
            "max_integral_speed_m_s", "max_linear_speed_m_s", "max_angular_speed_rad_s",
            "max_wheel_speed_rad_s", "max_linear_accel_m_s2", "max_angular_accel_rad_s2",
            "control_rate_hz",
        )  # fmt: skip
        for name in (*nonnegative, *positive):
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            ok = ok and math.isfinite(value) and (value > 0.0 or name in nonnegative)
            if not ok or value < 0.0:
                bound = ">= 0" if name in nonnegative else "> 0"
                msg = f"ControllerConfig.{name} must be a finite number {bound}, got {value!r}"
                raise ControllerError(msg)
        if self.kp_1_s / self.control_rate_hz > 1.0:
            msg = (
                f"ControllerConfig.kp_1_s = {self.kp_1_s} is above the control rate "
                f"{self.control_rate_hz} Hz: the discrete loop would overshoot every step"
            )
            raise ControllerError(msg)

    @property
    def period_s(self) -> float:
        """Control period, s."""
        return 1.0 / self.control_rate_hz


@dataclass(frozen=True)
class ControlOutput:
    """One control step.

    Attributes:
        twist: Body twist command ``(vx, vy, wz)``, m/s and rad/s, within every limit.
        reference: The reference at the pose's own time (for error reporting).
        position_error_m: |desired - measured position| at the pose's time, m.
        heading_error_rad: ``wrap(yaw - desired yaw)`` at the pose's time, rad.
        limited: True when an acceleration, speed or wheel-speed limit changed the command.
    """

    twist: FloatArray
    reference: TrajectorySample
    position_error_m: float
    heading_error_rad: float
    limited: bool


class TrackingController:
    """Follows a trajectory: call :meth:`command` once per control period.

    Args:
        trajectory: The reference; time 0 is its start.
        config: Gains and limits.
    """

    def __init__(self, trajectory: Trajectory, config: ControllerConfig | None = None) -> None:
        self.trajectory = trajectory
        self.config = config if config is not None else ControllerConfig()
        self._history: deque[tuple[float, Vec3]] = deque(maxlen=256)
        self._last: Vec3 = (0.0, 0.0, 0.0)
        self._integral: Vec3 = (0.0, 0.0, 0.0)
        self._wheel_rows = _wheel_rows(self.config.geometry)

    def reset(self) -> None:
        """Forget past commands and the integral (the robot is taken to be at rest)."""
        self._history.clear()
        self._last = (0.0, 0.0, 0.0)
        self._integral = (0.0, 0.0, 0.0)

    @property
    def last_twist(self) -> FloatArray:
        """The last command, ``(vx, vy, wz)``."""
        return np.array(self._last)

    def predict(self, pose: Pose2D, from_s: float, to_s: float) -> Pose2D:
        """Pose at ``to_s`` from a pose at ``from_s``, moved by the commands in effect then."""
        if to_s <= from_s or not self._history:
            return pose  # nothing in flight (e.g. lockstep: the command acts at once)
        # Only the newest commands can overlap [from_s, to_s]: walk back from the end (the
        # history is in time order) instead of over all of it at every control step.
        recent: list[tuple[float, Vec3]] = []
        for entry in reversed(self._history):
            recent.append(entry)
            if entry[0] <= from_s:
                break
        recent.reverse()
        x, y, yaw = float(pose.x), float(pose.y), float(pose.yaw)
        for i, (start, (vx, vy, wz)) in enumerate(recent):
            end = recent[i + 1][0] if i + 1 < len(recent) else math.inf
            lo, hi = max(from_s, start), min(to_s, end)
            if hi > lo:
                span = hi - lo
                dx, dy, dyaw = _arc_step(vx * span, vy * span, wz * span, yaw)
                x, y, yaw = x + dx, y + dy, yaw + dyaw
        return Pose2D(x, y, yaw)

    def command(
        self, t_s: float, pose: Pose2D, *, pose_time_s: float | None = None
    ) -> ControlOutput:
        """The body twist to send now.

        Args:
            t_s: Trajectory time now (s since the trajectory's start).
            pose: Measured pose ``(x, y, yaw)`` in the trajectory's frame.
            pose_time_s: Trajectory time of the pose measurement; None: ``t_s``.

        Returns:
            The command and the tracking error at the pose's time.
        """
        c = self.config
        dt = c.period_s
        measured_s = t_s if pose_time_s is None else pose_time_s
        effect_s = t_s + c.latency_s
        px, py, pyaw = self.predict(pose, measured_s, effect_s)
        now_ref = self.trajectory.sample_at(measured_s)
        sx, sy, syaw = self.trajectory.sample_at(effect_s).pose
        ex, ey, eyaw = self.trajectory.sample_at(effect_s + dt).pose

        error_x, error_y, error_yaw = sx - px, sy - py, wrap_angle_of(syaw - pyaw)
        ff_x, ff_y, ff_yaw = (ex - sx) / dt, (ey - sy) / dt, wrap_angle_of(eyaw - syaw) / dt
        ix, iy, iyaw = self._integral
        max_integral_m_s = c.max_integral_speed_m_s
        integral = (
            _clamp_integral(ix + error_x * dt, c.ki_1_s2, max_integral_m_s),
            _clamp_integral(iy + error_y * dt, c.ki_1_s2, max_integral_m_s),
            _clamp_integral(iyaw + error_yaw * dt, c.ki_yaw_1_s2, max_integral_m_s),
        )
        world_x = ff_x + c.kp_1_s * error_x + c.ki_1_s2 * integral[0]
        world_y = ff_y + c.kp_1_s * error_y + c.ki_1_s2 * integral[1]
        world_yaw = ff_yaw + c.k_yaw_1_s * error_yaw + c.ki_yaw_1_s2 * integral[2]
        bx, by, byaw = _body_increment(world_x * dt, world_y * dt, world_yaw * dt, pyaw)
        limited_twist, limited = self._limit((bx / dt, by / dt, byaw / dt))
        if not limited:
            self._integral = integral
        self._last = limited_twist
        self._history.append((effect_s, limited_twist))
        (rx, ry, ryaw) = now_ref.pose
        position_error = math.hypot(rx - pose.x, ry - pose.y)
        heading_error = wrap_angle_of(pose.yaw - ryaw)
        return ControlOutput(
            np.array(limited_twist), now_ref.as_sample(), position_error, heading_error, limited
        )

    def record(self, t_s: float, twist: FloatArray) -> None:
        """Note a command another law sent at trajectory time ``t_s`` (a fallback stays current).

        It joins the commands in flight (for the latency prediction) and is the base of the
        next acceleration limit.
        """
        vx, vy, wz = (float(v) for v in np.asarray(twist, dtype=np.float64))
        self._last = (vx, vy, wz)
        self._history.append((t_s + self.config.latency_s, self._last))

    def stop(self, t_s: float) -> FloatArray:
        """Record a zero command (the robot is being stopped) and return it."""
        self._last = (0.0, 0.0, 0.0)
        self._history.append((t_s + self.config.latency_s, self._last))
        return np.zeros(3)

    def _limit(self, twist: Vec3) -> tuple[Vec3, bool]:
        """The acceleration limit, then ``MecanumGeometry.limit_twist``'s, in floats."""
        c = self.config
        dt = c.period_s
        (vx, vy, wz), (lx, ly, lz) = twist, self._last
        cx, cy, cz = vx - lx, vy - ly, wz - lz
        linear = math.hypot(cx, cy)
        scale = min(
            1.0,
            c.max_linear_accel_m_s2 * dt / linear if linear > 0.0 else 1.0,
            c.max_angular_accel_rad_s2 * dt / abs(cz) if cz != 0.0 else 1.0,
        )
        limited = scale < 1.0
        out = (lx + cx * scale, ly + cy * scale, lz + cz * scale)
        speed_scale = _limit_scale(
            out,
            self._wheel_rows,
            max_wheel_speed=c.max_wheel_speed_rad_s,
            max_linear_speed=c.max_linear_speed_m_s,
            max_angular_speed=c.max_angular_speed_rad_s,
        )
        final = (
            out
            if speed_scale >= 1.0
            else (out[0] * speed_scale, out[1] * speed_scale, out[2] * speed_scale)
        )
        return final, limited or final != out


def _wheel_rows(geometry: MecanumGeometry) -> tuple[Vec3, ...]:
    """The rows of ``geometry.jacobian`` as floats: wheel speed = row . twist, rad/s."""
    return tuple((float(r[0]), float(r[1]), float(r[2])) for r in geometry.jacobian)


def _limit_scale(
    twist: Vec3,
    wheel_rows: tuple[Vec3, ...],
    *,
    max_wheel_speed: float,
    max_linear_speed: float,
    max_angular_speed: float,
) -> float:
    """``MecanumGeometry.limit_scale`` of one twist, in floats (limits already checked > 0).

    Raises:
        ValueError: The twist is not finite.
    """
    vx, vy, wz = twist
    if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(wz)):
        msg = f"twist must be finite, got {twist!r}"
        raise ValueError(msg)
    wheel_peak = max(abs(r[0] * vx + r[1] * vy + r[2] * wz) for r in wheel_rows)
    linear, angular = math.hypot(vx, vy), abs(wz)
    return min(
        1.0,
        max_wheel_speed / wheel_peak if wheel_peak > 0.0 else math.inf,
        max_linear_speed / linear if linear > 0.0 else math.inf,
        max_angular_speed / angular if angular > 0.0 else math.inf,
    )


def _clamp_integral(value: float, gain: float, max_integral_speed_m_s: float) -> float:
    """An integral clamped so that ``gain`` times it is at most the speed (0 when the gain is)."""
    if gain <= 0.0:
        return 0.0
    bound = max_integral_speed_m_s / gain
    return min(max(value, -bound), bound)


def _arc_step(dx: float, dy: float, dyaw: float, yaw_rad: float) -> Vec3:
    """``arc_displacement`` of one body increment, in floats."""
    s_over, c_over = arc_coefficients(dyaw)
    local_x = s_over * dx - c_over * dy
    local_y = c_over * dx + s_over * dy
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return c * local_x - s * local_y, s * local_x + c * local_y, dyaw


def body_twist_for_displacement(world_delta: ArrayLike, yaw_rad: float) -> FloatArray:
    """Body-frame increment that, held constant, moves a robot by ``world_delta``.

    The exact inverse of :func:`mecanum_kinematics.odometry.arc_displacement`: a constant body
    twist traces an arc, so the world displacement is ``R(yaw) M(dyaw) body`` with
    ``M = [[S, -C], [C, S]]``, ``S = sin(a)/a``, ``C = (1 - cos a)/a``.

    Args:
        world_delta: ``(dx, dy, dyaw)`` in the world frame, m and rad.
        yaw_rad: Heading at the start, rad.

    Returns:
        Body-frame ``(dx, dy, dyaw)``.
    """
    dx, dy, dyaw = (float(v) for v in np.asarray(world_delta, dtype=np.float64))
    return np.array(_body_increment(dx, dy, dyaw, yaw_rad))


def _body_increment(dx: float, dy: float, dyaw: float, yaw_rad: float) -> Vec3:
    """:func:`body_twist_for_displacement` in floats."""
    if abs(dyaw) < 1e-6:
        s_over, c_over = 1.0 - dyaw * dyaw / 6.0, dyaw / 2.0
    else:
        s_over, c_over = math.sin(dyaw) / dyaw, (1.0 - math.cos(dyaw)) / dyaw
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    local_x = cy * dx + sy * dy
    local_y = -sy * dx + cy * dy
    norm = s_over * s_over + c_over * c_over
    return (
        (s_over * local_x + c_over * local_y) / norm,
        (-c_over * local_x + s_over * local_y) / norm,
        dyaw,
    )
