"""The excitation run for identification (``--trajectory excitation``).

Speed steps forward, sideways, on both diagonals and in rotation, each out and back (both
directions) at two speeds, with pauses at rest between them (the gyro bias and the servos' step
responses). Every move starts and ends at the start pose, so the robot stays within +-0.5 m of
it: the run fits a 2 m x 2 m room with the robot's own size. About 145 s, within the
default limits (speed, acceleration, wheel acceleration), so the tracker follows it unslowed.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mecanum_trajectory.trajectories.base import Trajectory, Vec3

FloatArray = NDArray[np.float64]

REACH_M = 0.5
"""Longest excursion from the start along x or y, m."""


@dataclass(frozen=True)
class _Trapezoid:
    """Rest-to-rest over ``distance`` at constant acceleration, cruise, constant deceleration.

    The speed has corners (unlike the square's raised-cosine ramps): a servo's lag shows at
    each corner, which is what makes its time constant observable apart from its dead time.
    """

    distance: float
    speed: float
    accel: float

    @property
    def ramp_s(self) -> float:
        return self.peak_speed / self.accel

    @property
    def peak_speed(self) -> float:
        return min(self.speed, math.sqrt(self.accel * self.distance))

    @property
    def duration_s(self) -> float:
        v, ta = self.peak_speed, self.ramp_s
        return 2.0 * ta + (self.distance - v * ta) / v

    def evaluate(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        v, ta, a, d, dur = self.peak_speed, self.ramp_s, self.accel, self.distance, self.duration_s
        up, down = tau < ta, tau > dur - ta
        rest = np.clip(dur - tau, 0.0, ta)
        s = np.where(
            up, 0.5 * a * tau**2, np.where(down, d - 0.5 * a * rest**2, v * (tau - 0.5 * ta))
        )
        sd = np.where(up, a * tau, np.where(down, a * rest, v))
        sdd = np.where(up, a, np.where(down, -a, 0.0))
        return s, sd, sdd

    def evaluate_at(self, tau: float) -> Vec3:
        """:meth:`evaluate` at one time: distance, speed and acceleration along the move."""
        v, ta, a, d, dur = self.peak_speed, self.ramp_s, self.accel, self.distance, self.duration_s
        if tau < ta:
            return 0.5 * a * (tau * tau), a * tau, a
        if tau > dur - ta:
            rest = min(max(dur - tau, 0.0), ta)
            return d - 0.5 * a * (rest * rest), a * rest, -a
        return v * (tau - 0.5 * ta), v, 0.0


@dataclass(frozen=True)
class _Move:
    direction: tuple[float, float, float]  # unit (x, y, yaw) in the start frame; zeros: a pause
    profile: _Trapezoid | None
    pause_s: float


class Excitation(Trajectory):
    """Out-and-back speed steps on every body axis, with pauses (module docstring).

    Args:
        speeds_m_s: Cruise speeds of the translations, m/s (each axis is driven at each).
        turn_rates_rad_s: Cruise yaw rates of the turns on the spot, rad/s.
        accel_m_s2: Acceleration of the translations, m/s^2 (0.7: a diagonal then needs
            24.7 rad/s^2 at the wheels, inside the default 25 rad/s^2 limit).
        turn_accel_rad_s2: Yaw acceleration of the turns, rad/s^2 (4.5: 24.8 rad/s^2 at the
            wheels).
        pause_s: Rest between moves, s.
        first_pause_s: Rest at the start and the end, s.
    """

    def __init__(
        self,
        *,
        speeds_m_s: tuple[float, ...] = (0.08, 0.16),
        turn_rates_rad_s: tuple[float, ...] = (0.5, 1.0),
        accel_m_s2: float = 0.7,
        turn_accel_rad_s2: float = 4.5,
        pause_s: float = 1.0,
        first_pause_s: float = 3.0,
    ) -> None:
        super().__init__("excitation")
        diag = 1.0 / math.sqrt(2.0)
        axes = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (diag, diag, 0.0), (diag, -diag, 0.0)]
        moves: list[_Move] = [_Move((0.0, 0.0, 0.0), None, first_pause_s)]
        for speed in speeds_m_s:
            for axis in axes:
                line = _Trapezoid(REACH_M, speed, accel_m_s2)
                for sign in (1.0, -1.0):
                    moves.append(_Move((sign * axis[0], sign * axis[1], 0.0), line, 0.0))
                    moves.append(_Move((0.0, 0.0, 0.0), None, pause_s))
        for rate in turn_rates_rad_s:
            turn = _Trapezoid(2.0 * math.pi, rate, turn_accel_rad_s2)
            for sign in (1.0, -1.0):
                moves.append(_Move((0.0, 0.0, sign), turn, 0.0))
                moves.append(_Move((0.0, 0.0, 0.0), None, pause_s))
        moves.append(_Move((0.0, 0.0, 0.0), None, first_pause_s))
        self._moves = tuple(moves)
        durations = [m.profile.duration_s if m.profile else m.pause_s for m in moves]
        self._starts = np.cumsum([0.0, *durations])
        starts = [np.zeros(3)]
        for m in moves:
            step = m.profile.distance if m.profile else 0.0
            starts.append(starts[-1] + step * np.asarray(m.direction))
        self._poses = starts
        self._start_times_s = tuple(float(v) for v in self._starts)  # for the scalar path
        self._start_poses = tuple((float(p[0]), float(p[1]), float(p[2])) for p in starts)

    @property
    def _base_duration_s(self) -> float:
        return float(self._starts[-1])

    def _evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        n = t_s.shape[0]
        pose, vel, acc = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
        index = np.clip(
            np.searchsorted(self._starts, t_s, side="right") - 1, 0, len(self._moves) - 1
        )
        for i, move in enumerate(self._moves):
            mask = index == i
            if not np.any(mask):
                continue
            pose[mask] = self._poses[i]
            if move.profile is None:
                continue
            s, sd, sdd = move.profile.evaluate(t_s[mask] - self._starts[i])
            u = np.asarray(move.direction)
            pose[mask] += s[:, None] * u
            vel[mask] = sd[:, None] * u
            acc[mask] = sdd[:, None] * u
        return pose, vel, acc

    def _evaluate_at(self, t_s: float) -> tuple[Vec3, Vec3, Vec3]:
        starts = self._start_times_s
        i = min(max(bisect.bisect_right(starts, t_s) - 1, 0), len(self._moves) - 1)
        move, (x0, y0, yaw0) = self._moves[i], self._start_poses[i]
        if move.profile is None:
            return (x0, y0, yaw0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        s, sd, sdd = move.profile.evaluate_at(t_s - starts[i])
        ux, uy, uyaw = move.direction
        pose = (x0 + s * ux, y0 + s * uy, yaw0 + s * uyaw)
        return pose, (sd * ux, sd * uy, sd * uyaw), (sdd * ux, sdd * uy, sdd * uyaw)


__all__ = ["REACH_M", "Excitation"]
