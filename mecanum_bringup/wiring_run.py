"""The motions of ``mecanum-bringup check-wiring`` and what they record.

No rclpy. :func:`run_check` drives a :class:`WiringRobot` (the simulated robot in-process, or the
board through the serial driver) in fixed state cycles: each servo alone forward and back, then
(with the wiring found) forward and back and on the spot and back. Total motion: about 14 s;
each leg returns, so the robot stays within a few centimetres of its start (bounded below 0.3 m
by :data:`MAX_TRAVEL_M`). :mod:`mecanum_bringup.wiring_check` analyses the record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from mecanum_bringup.wiring_check import (
    MotionObservation,
    PulseObservation,
    WiringFindings,
    analyse,
    assign_wiring,
)
from mecanum_description.wiring import Wiring

FloatArray = NDArray[np.float64]

PERIOD_S = 0.01
PULSE_RAD_S = 3.0
PULSE_S = 0.4
EARLY_S = 0.1
REST_S = 0.3
DRIVE_RAD_S = 5.0
RAMP_S = 0.3
HOLD_S = 0.6
SETTLE_S = 0.1
SPOT_RAD_S = 2.5
SPOT_S = 1.0
MAX_MOTION_S = 30.0
MAX_TRAVEL_M = 0.3
GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class Sample:
    """One state cycle as the host sees it (servo order)."""

    wheel_positions: FloatArray
    gyro: FloatArray
    accel: FloatArray
    orientation: FloatArray  # (x, y, z, w)


class WiringRobot(Protocol):
    """A robot the check can drive: one command per state cycle, one sample back."""

    def cycle(self, command: FloatArray) -> Sample:
        """Send the servo-order wheel command (rad/s), wait one cycle, return the state."""
        ...

    def stop(self) -> None:
        """Stop the wheels now (after Ctrl-C or an error)."""
        ...


def _rotation(q: FloatArray) -> FloatArray:
    x, y, z, w = (float(v) for v in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _linear_accel(s: Sample) -> FloatArray:
    """Body-frame acceleration with gravity removed through the IMU's orientation (x, y)."""
    r = _rotation(s.orientation)
    gravity_body = r.T @ np.array([0.0, 0.0, GRAVITY_M_S2])
    return np.asarray(s.accel - gravity_body, dtype=np.float64)[:2]


class _Recorder:
    def __init__(self, robot: WiringRobot) -> None:
        self.robot = robot
        self.motion_s = 0.0

    def run(self, command: FloatArray, seconds: float) -> list[Sample]:
        n = max(1, round(seconds / PERIOD_S))
        moving = bool(np.any(command != 0.0))
        out: list[Sample] = []
        for _ in range(n):
            if moving:
                self.motion_s += PERIOD_S
                if self.motion_s > MAX_MOTION_S + 1e-9:
                    msg = f"the check would move longer than {MAX_MOTION_S:g} s"
                    raise RuntimeError(msg)
            out.append(self.robot.cycle(command))
        return out


def _rest_noise(rest: list[Sample]) -> tuple[FloatArray, float, float, float]:
    """Mean and spread of the accelerometer (x, y) and the gyro (z) at rest."""
    acc = np.array([_linear_accel(s) for s in rest])
    gz = np.array([s.gyro[2] for s in rest])
    return acc.mean(axis=0), float(acc.std(axis=0).max()), float(gz.std()), float(gz.mean())


PAIRS: tuple[tuple[int, int, int, int], ...] = tuple(
    tuple(int(v) for v in c)  # type: ignore[misc]
    for i, j in ((0, 1), (2, 3), (0, 2), (1, 3), (0, 3), (1, 2))
    for r in (1, -1)
    for c in [np.eye(4, dtype=int)[i] + r * np.eye(4, dtype=int)[j]]
)
"""The pulses: every pair of servos, turning the same way and opposite ways (servo order).

For each pair exactly one of the two is a rigid motion of a Mecanum base (no wheel slips):
that is what makes the pulses readable."""


def pulse(rec: _Recorder, command: tuple[int, int, int, int]) -> PulseObservation:
    """The servos of ``command`` forward, rest, back, rest."""
    rest = rec.run(np.zeros(4), REST_S)
    acc0, acc_std, gz_std, gz0 = _rest_noise(rest[len(rest) // 2 :])
    cmd = PULSE_RAD_S * np.array(command, dtype=np.float64)
    fwd = rec.run(cmd, PULSE_S)
    early = max(1, round(EARLY_S / PERIOD_S))
    acc = np.array([_linear_accel(s) for s in fwd[:early]]) - acc0
    yaw = float(sum(s.gyro[2] - gz0 for s in fwd) * PERIOD_S)
    enc = fwd[-1].wheel_positions - rest[-1].wheel_positions
    rec.run(np.zeros(4), REST_S)
    rec.run(-cmd, PULSE_S)
    n = len(fwd)
    return PulseObservation(
        command=command,
        speed_rad_s=PULSE_RAD_S,
        duration_s=n * PERIOD_S,
        encoder_rad=(float(enc[0]), float(enc[1]), float(enc[2]), float(enc[3])),
        accel_m_s2=(float(acc[:, 0].mean()), float(acc[:, 1].mean())),
        accel_noise_m_s2=acc_std / math.sqrt(early),
        yaw_rad=yaw,
        yaw_noise_rad=gz_std * PERIOD_S * math.sqrt(n),
    )


def _servo_command(wiring: Wiring, by_wheel: FloatArray) -> FloatArray:
    """Servo-order command that gives the wheels (FL FR RL RR) ``by_wheel`` on this wiring."""
    idx = wiring.wheel_index
    return np.array([wiring.wheel_sign[i] * by_wheel[idx[i]] for i in range(4)])


def _leg(rec: _Recorder, wiring: Wiring, sense: float) -> tuple[list[Sample], int, int]:
    """Ramp up, hold, ramp down, rest; returns the samples and the ends of ramp-up and hold."""
    samples: list[Sample] = []
    ramp = max(1, round(RAMP_S / PERIOD_S))
    for k in range(ramp):
        speed = sense * DRIVE_RAD_S * (k + 1) / ramp
        samples += rec.run(_servo_command(wiring, np.full(4, speed)), PERIOD_S)
    up_end = len(samples)
    samples += rec.run(_servo_command(wiring, np.full(4, sense * DRIVE_RAD_S)), HOLD_S)
    hold_end = len(samples)
    for k in range(ramp):
        speed = sense * DRIVE_RAD_S * (ramp - k - 1) / ramp
        samples += rec.run(_servo_command(wiring, np.full(4, speed)), PERIOD_S)
    samples += rec.run(np.zeros(4), REST_S)
    return samples, up_end, hold_end


def _fill_missed(values: FloatArray, samples: list[Sample]) -> FloatArray:
    """``values`` (one row per sample) with each missed cycle's row interpolated.

    A missed cycle hands the host the last good state again (the same sample twice); the
    interval it stood for is then lost, and counting the stale reading twice would put one
    period's acceleration (at 0.7 m/s^2, 7 mm/s) into the integrated speed.
    """
    out = np.array(values, dtype=np.float64)
    for k in range(1, len(samples) - 1):
        last, this = samples[k - 1], samples[k]
        if np.array_equal(last.accel, this.accel) and np.array_equal(
            last.wheel_positions, this.wheel_positions
        ):
            out[k] = 0.5 * (out[k - 1] + out[k + 1])
    return out


def _mean_turn_rad(wiring: Wiring, sample: Sample, start: Sample) -> float:
    """How far the wheels turned forward from ``start`` to ``sample``, on average, rad."""
    sign = np.asarray(wiring.wheel_sign, dtype=np.float64)
    return float(np.mean(sign * (sample.wheel_positions - start.wheel_positions)))


def _speed_scale(
    samples: list[Sample], start: Sample, wiring: Wiring, radius_m: float, steady: NDArray[np.bool_]
) -> float:
    """Accelerometer speed over wheel speed in one leg that starts and ends at rest.

    The accelerometer's running integral ``v_a`` is fitted to ``s * v_w + b * t`` over the
    ``steady`` samples (the hold and the final rest: on the ramps the rollers slip): ``v_w`` the
    wheels' mean surface speed at the configured radius (encoders, central differences), ``b``
    the accelerometer's offset along x (what gravity removal and the chip leave). The rest
    pins ``b``, the hold ``s``: the effective radius over the configured one.
    """
    accel = _fill_missed(np.array([_linear_accel(s)[0] for s in samples]), samples)
    v_accel = np.cumsum(accel) * PERIOD_S
    turned = [_mean_turn_rad(wiring, s, start) for s in samples]
    turned_rad = _fill_missed(np.array(turned), samples)
    v_wheels = radius_m * np.gradient(np.concatenate([[0.0], turned_rad]), PERIOD_S)[1:]
    t = PERIOD_S * np.arange(1, len(samples) + 1)
    design = np.column_stack([v_wheels, t])[steady]
    (scale, _), *_ = np.linalg.lstsq(design, v_accel[steady], rcond=None)
    return float(scale)


def drive_forward(rec: _Recorder, wiring: Wiring, radius_m: float) -> MotionObservation:
    """Forward and back; the speed the accelerometer measures over the one the wheels count.

    Each leg gives one estimate of the effective radius over the configured one
    (:func:`_speed_scale`); the two must agree.
    """
    rest = rec.run(np.zeros(4), 2.0 * REST_S)
    scales: list[float] = []
    start = rest[-1]
    settle = round(SETTLE_S / PERIOD_S)
    turned_rad = 0.0
    for sense in (1.0, -1.0):
        samples, up_end, hold_end = _leg(rec, wiring, sense)
        if sense > 0.0:
            turned_rad = _mean_turn_rad(wiring, samples[hold_end], start)
        steady = np.zeros(len(samples), dtype=bool)
        steady[up_end + settle : hold_end] = True
        steady[hold_end + up_end + settle :] = True  # the rest after the ramp down (as long)
        scales.append(_speed_scale(samples, start, wiring, radius_m, steady))
        start = samples[-1]
    hold_m_s = DRIVE_RAD_S * radius_m
    return MotionObservation(turned_rad, scales[0] * hold_m_s, scales[1] * hold_m_s, hold_m_s)


def turn_on_spot(
    rec: _Recorder, wiring: Wiring, radius_m: float, lx_plus_ly_m: float
) -> MotionObservation:
    """Turn left then back; yaw from the gyro on both legs, from the wheels with R / L."""
    side = np.array([-1.0, 1.0, -1.0, 1.0])
    yaws: list[float] = []
    wheel_yaws: list[float] = []
    rest = rec.run(np.zeros(4), REST_S)
    gz0 = float(np.mean([s.gyro[2] for s in rest]))
    start = rest[-1]
    for sense in (1.0, -1.0):
        leg = rec.run(_servo_command(wiring, sense * SPOT_RAD_S * side), SPOT_S)
        leg += rec.run(np.zeros(4), REST_S)
        yaws.append(float(sum(s.gyro[2] - gz0 for s in leg) * PERIOD_S))
        dq = _servo_command(wiring, leg[-1].wheel_positions - start.wheel_positions)
        wheel_yaws.append(float(radius_m * np.dot(side, dq) / (4.0 * lx_plus_ly_m)))
        start = leg[-1]
    # The two legs' magnitudes (they turn in opposite senses).
    return MotionObservation(
        wheel_rad=float(np.mean(np.abs(wheel_yaws))) * lx_plus_ly_m / radius_m,
        imu_value=abs(yaws[0]),
        imu_value_check=abs(yaws[1]),
        wheel_value=float(np.mean(np.abs(wheel_yaws))),
    )


def run_check(
    robot: WiringRobot, *, radius_m: float, lx_m: float, ly_m: float, gyro_scale_std: float = 0.01
) -> WiringFindings:
    """The whole routine: four pulses, then forward and on the spot with the wiring found."""
    rec = _Recorder(robot)
    pulses = [pulse(rec, c) for c in PAIRS]
    wiring, confidence, _ = assign_wiring(pulses, radius_m=radius_m, lx_m=lx_m, ly_m=ly_m)
    forward = spot = None
    if min(confidence.values()) > 0.5 and wiring.roller_layout == "X":
        forward = drive_forward(rec, wiring, radius_m)
        spot = turn_on_spot(rec, wiring, radius_m, lx_m + ly_m)
    rec.run(np.zeros(4), PERIOD_S)
    return analyse(
        pulses,
        forward,
        spot,
        radius_m=radius_m,
        lx_m=lx_m,
        ly_m=ly_m,
        gyro_scale_std=gyro_scale_std,
    )


class SimRobot:
    """The simulated robot in-process, with the realistic chain when given (no ROS).

    ``max_travel_m``: the furthest the robot got from its start since the last reset (truth).
    """

    def __init__(
        self, config_file: str | Path | None, *, realistic: bool, seed: int | None
    ) -> None:
        from mecanum_description.realism import Realism  # noqa: PLC0415
        from mecanum_sim.stepper import build_sim  # noqa: PLC0415 (loads MuJoCo)

        realism = Realism.REALISTIC if realistic else Realism.IDEAL
        self.sim, self.chain = build_sim(config_file, realism=realism, seed=seed)
        self.reset()

    def reset(self) -> None:
        """At rest at the origin, a fresh boot of the chain."""
        self.sim.reset()
        if self.chain is not None:
            self.chain.reset()
        self.max_travel_m = 0.0

    def cycle(self, command: FloatArray) -> Sample:
        """One state cycle."""
        if self.chain is not None:
            self.chain.advance(self.sim, np.asarray(command, dtype=np.float64), PERIOD_S)
            seen = self.chain.observation(self.sim)
            imu, wheels = seen.imu, seen.wheel_positions
        else:
            self.sim.step(command, PERIOD_S)
            imu, wheels = self.sim.imu, self.sim.wheel_positions
        pose = self.sim.pose
        self.max_travel_m = max(self.max_travel_m, math.hypot(pose.x, pose.y))
        return Sample(np.array(wheels), imu.gyro, imu.accel, imu.orientation)

    def stop(self) -> None:
        """One cycle with the wheels commanded to zero."""
        self.cycle(np.zeros(4))


__all__ = ["MAX_MOTION_S", "Sample", "SimRobot", "WiringRobot", "run_check"]
