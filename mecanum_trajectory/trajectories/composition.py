"""Wrappers that compose with any trajectory (laps, soft start, rigid move)."""

from __future__ import annotations

import math

import numpy as np

from mecanum_kinematics.frames import wrap_angle
from mecanum_kinematics.odometry import Pose2D
from mecanum_trajectory.errors import TrajectoryError
from mecanum_trajectory.trajectories.base import FloatArray, Trajectory, Vec3, positive


class Laps(Trajectory):
    """``laps`` repetitions of a closed trajectory (one that ends where it starts).

    Raises:
        TrajectoryError: ``laps`` < 1, or the trajectory does not end at its start pose.
    """

    def __init__(self, inner: Trajectory, laps: int) -> None:
        if isinstance(laps, bool) or not isinstance(laps, int) or laps < 1:
            msg = f"laps must be an integer >= 1, got {laps!r}"
            raise TrajectoryError(msg)
        super().__init__(inner.name)
        if laps > 1:
            start, end = inner.start_pose(), inner.end_pose()
            gap = math.hypot(end.x - start.x, end.y - start.y)
            turn = abs(float(wrap_angle(end.yaw - start.yaw)))
            if gap > 1e-6 or turn > 1e-6:
                msg = (
                    f"trajectory '{inner.name}' does not end where it starts "
                    f"(gap {gap:.4g} m, {turn:.4g} rad), so it cannot repeat {laps} laps"
                )
                raise TrajectoryError(msg)
        self.inner = inner
        self.laps = laps

    @property
    def lap_duration_s(self) -> float:
        """Duration of one lap, s."""
        return self.inner.duration_s

    @property
    def _base_duration_s(self) -> float:
        return self.laps * self.inner.duration_s

    def _evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        d = self.inner.duration_s
        local = np.where(t_s >= self._base_duration_s, d, np.mod(t_s, d))
        s = self.inner.sample(local)
        return s.pose.copy(), s.velocity.copy(), s.acceleration.copy()

    def _evaluate_at(self, t_s: float) -> tuple[Vec3, Vec3, Vec3]:
        d = self.inner.duration_s
        return self.inner._point_at(d if t_s >= self._base_duration_s else t_s % d)


class SoftStart(Trajectory):
    """The same path, with the speed ramped up from rest and down to rest over ``ramp_s``.

    Time is warped: ``tau(t)`` has a smoothstep rate ``tau' = 3u^2 - 2u^3`` over each ramp, so the
    reference starts and ends at rest with continuous acceleration, and the whole path is still
    covered. The duration grows by ``ramp_s``. This makes the thesis's curves (which start at full
    speed) feasible for a robot at rest.
    """

    def __init__(self, inner: Trajectory, ramp_s: float) -> None:
        super().__init__(inner.name)
        self.ramp_s = positive("ramp_s", ramp_s)
        if inner.duration_s < self.ramp_s:
            msg = (
                f"trajectory '{inner.name}' ({inner.duration_s:.3g} s) is shorter than its "
                f"ramp ({self.ramp_s:.3g} s)"
            )
            raise TrajectoryError(msg)
        self.inner = inner

    @property
    def _base_duration_s(self) -> float:
        return self.inner.duration_s + self.ramp_s

    def warp(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``tau(t)``, ``tau'(t)``, ``tau''(t)`` for t in [0, duration]."""
        r, total, d = self.ramp_s, self._base_duration_s, self.inner.duration_s
        u_up = np.clip(t_s / r, 0.0, 1.0)
        u_dn = np.clip((total - t_s) / r, 0.0, 1.0)
        up = t_s < r
        down = t_s > total - r
        tau = np.where(
            up,
            r * (u_up**3 - 0.5 * u_up**4),
            np.where(down, d - r * (u_dn**3 - 0.5 * u_dn**4), t_s - 0.5 * r),
        )
        rate = np.where(
            up, 3 * u_up**2 - 2 * u_up**3, np.where(down, 3 * u_dn**2 - 2 * u_dn**3, 1.0)
        )
        rate_dot = np.where(
            up, 6 * u_up * (1 - u_up) / r, np.where(down, -6 * u_dn * (1 - u_dn) / r, 0.0)
        )
        return tau, rate, rate_dot

    def warp_at(self, t_s: float) -> Vec3:
        """:meth:`warp` at one time: ``tau(t)``, ``tau'(t)``, ``tau''(t)``."""
        r, d = self.ramp_s, self.inner.duration_s
        total = d + r  # = _base_duration_s
        if t_s < r:
            u = min(max(t_s / r, 0.0), 1.0)
            return r * (u**3 - 0.5 * u**4), 3 * (u * u) - 2 * u**3, 6 * u * (1 - u) / r
        if t_s > total - r:
            u = min(max((total - t_s) / r, 0.0), 1.0)
            return d - r * (u**3 - 0.5 * u**4), 3 * (u * u) - 2 * u**3, -6 * u * (1 - u) / r
        return t_s - 0.5 * r, 1.0, 0.0

    def _evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        tau, rate, rate_dot = self.warp(t_s)
        s = self.inner.sample(tau)
        vel = s.velocity * rate[:, None]
        acc = s.acceleration * (rate * rate)[:, None] + s.velocity * rate_dot[:, None]
        return s.pose.copy(), vel, acc

    def _evaluate_at(self, t_s: float) -> tuple[Vec3, Vec3, Vec3]:
        tau, rate, rate_dot = self.warp_at(t_s)
        pose, (vx, vy, vyaw), (ax, ay, ayaw) = self.inner._point_at(tau)
        rate2 = rate * rate
        acc = (
            ax * rate2 + vx * rate_dot,
            ay * rate2 + vy * rate_dot,
            ayaw * rate2 + vyaw * rate_dot,
        )
        return pose, (vx * rate, vy * rate, vyaw * rate), acc


class Transformed(Trajectory):
    """A trajectory moved rigidly: rotated by ``offset.yaw``, then shifted by the offset."""

    def __init__(self, inner: Trajectory, offset: Pose2D) -> None:
        super().__init__(inner.name)
        self.inner = inner
        self.offset = Pose2D(float(offset.x), float(offset.y), float(offset.yaw))

    @classmethod
    def starting_at(cls, inner: Trajectory, pose: Pose2D) -> Transformed:
        """Move ``inner`` so that its start pose becomes ``pose``."""
        s = inner.start_pose()
        yaw = pose.yaw - s.yaw
        c, sn = math.cos(yaw), math.sin(yaw)
        x = pose.x - (c * s.x - sn * s.y)
        y = pose.y - (sn * s.x + c * s.y)
        return cls(inner, Pose2D(x, y, yaw))

    @property
    def _base_duration_s(self) -> float:
        return self.inner.duration_s

    def _evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        s = self.inner.sample(t_s)
        c, sn = math.cos(self.offset.yaw), math.sin(self.offset.yaw)
        rot = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
        pose = s.pose @ rot.T + np.array([self.offset.x, self.offset.y, self.offset.yaw])
        return pose, s.velocity @ rot.T, s.acceleration @ rot.T

    def _evaluate_at(self, t_s: float) -> tuple[Vec3, Vec3, Vec3]:
        (x, y, yaw), (vx, vy, vyaw), (ax, ay, ayaw) = self.inner._point_at(t_s)
        ox, oy, oyaw = self.offset
        c, sn = math.cos(oyaw), math.sin(oyaw)
        pose = (c * x - sn * y + ox, sn * x + c * y + oy, yaw + oyaw)
        return (
            pose,
            (c * vx - sn * vy, sn * vx + c * vy, vyaw),
            (c * ax - sn * ay, sn * ax + c * ay, ayaw),
        )


def lap_count(trajectory: Trajectory) -> int:
    """Number of laps of a trajectory built from :class:`Laps` (1 if it has no Laps inside)."""
    inner: Trajectory = trajectory
    while isinstance(inner, (SoftStart, Transformed)):
        inner = inner.inner
    return inner.laps if isinstance(inner, Laps) else 1
