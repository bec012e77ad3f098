"""A synthetic robot for checking estimators: true motion and noisy encoders and gyro. Pure.

Not MuJoCo: a kinematic robot whose wheels differ from the belief by per-axis scale errors and a
heading coupling (a turn counted per metre of travel), with slip as a correlated random velocity
error, quantised encoders and a biased, scaled, noisy, quantised gyro with the firmware's
deadband, all drawn from the noise model the filter assumes
(:mod:`mecanum_kinematics.noise`), so a consistent filter must give NEES ~ 3 on it. It checks the
filter's algebra (tests, ``bench/estimation.py --synthetic``); the MuJoCo realistic profile is
the end-to-end check of the noise model itself.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mecanum_kinematics.frames import wrap_angle
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.noise import EstimationNoise
from mecanum_kinematics.pose import arc_displacement

FloatArray = NDArray[np.float64]
G = MecanumGeometry(0.04, 0.10, 0.12)
"""The geometry of the synthetic robot (the default robot's)."""


@dataclass(frozen=True)
class SyntheticRun:
    """Sensor streams and the truth at the wheel sample stamps.

    Attributes:
        stamps_s: Sample times, shape (N,), s.
        wheels_rad: Quantised encoder positions, shape (N, 4), rad.
        gyro_rad_s: Reported z rate, the mean over ``[t_k, t_k+1]``, shape (N,), rad/s.
        truth: True pose, shape (N, 3).
        bias_rad_s: The gyro's bias of this robot, rad/s.
        coupling_rad_m: The wheels' heading coupling ``(kx, ky)`` of this robot, rad/m.
    """

    stamps_s: FloatArray
    wheels_rad: FloatArray
    gyro_rad_s: FloatArray
    truth: FloatArray
    bias_rad_s: float
    coupling_rad_m: tuple[float, float]


def synthetic_run(
    twist_of_t: Callable[[float], tuple[float, float, float]],
    duration_s: float,
    *,
    seed: int,
    rate_hz: float = 50.0,
    noise: EstimationNoise | None = None,
    substeps: int = 4,
) -> SyntheticRun:
    """Drive ``twist_of_t`` (body twist at t, m/s and rad/s) with a robot drawn by ``seed``.

    Args:
        twist_of_t: The commanded body twist at each time.
        duration_s: Length of the run, s.
        seed: Draws the robot (scale errors, heading coupling, gyro bias and scale) and its
            noise.
        rate_hz: Sample rate of the encoders and the gyro, Hz.
        noise: The noise model (default: the packaged robot's).
        substeps: Integration steps of the true motion per sample.
    """
    n = noise if noise is not None else EstimationNoise()
    rng = np.random.default_rng(seed)
    scale_err = rng.normal(0.0, np.asarray(n.wheels.scale_std))
    bias = rng.normal(0.0, n.imu.bias_std_rad_s)
    gyro_scale = 1.0 + rng.normal(0.0, n.imu.scale_std)
    # Its own stream, so the other draws of a seed stay what they were before it was modelled.
    coupling = np.random.default_rng([seed, 1]).normal(0.0, n.wheels.heading_coupling_std_rad_m)
    dt = 1.0 / rate_hz
    h = dt / substeps
    steps = round(duration_s * rate_hz) + 1
    pose = np.zeros(3)
    wheel_body = np.zeros(3)  # integrated body increments the wheels report (their frame)
    slip = np.zeros(3)
    decay = np.exp(-h / np.asarray(n.wheels.slip_correlation_s))  # of the slip, per substep
    slip_k = np.asarray(n.wheels.slip_fraction)
    slip_a = np.asarray(n.wheels.slip_per_accel_s)
    lever = G.lx + G.ly
    stamps: list[float] = []
    wheels: list[FloatArray] = []
    gyro: list[float] = []
    truth: list[FloatArray] = []
    previous_v = np.zeros(3)
    rate_noise = n.imu.noise_density_rad_s_sqrt_hz
    for k in range(steps):
        t = k * dt
        stamps.append(t)
        q = G.jacobian @ wheel_body
        res = n.wheels.encoder_resolution_rad
        wheels.append(np.round(q / res) * res)
        truth.append(pose.copy())
        v_cmd = np.asarray(twist_of_t(t), dtype=np.float64)
        accel = math.hypot(*(v_cmd[:2] - previous_v[:2])) / dt
        previous_v = v_cmd
        gyro_sum = 0.0
        for _ in range(substeps):
            surface = abs(v_cmd[0]) + abs(v_cmd[1]) + lever * abs(v_cmd[2])
            sigma = slip_k * surface + slip_a * accel
            kick = np.sqrt(1 - decay * decay) * sigma * rng.normal(size=3) * [1, 1, 1 / lever]
            slip = decay * slip + kick
            v_true = v_cmd + slip
            # The wheels report the true motion with the robot's scale errors, minus the slip;
            # their heading misses the coupling's turn per metre travelled.
            wheel_body += v_cmd * (1.0 + scale_err) * h
            wheel_body[2] -= float(coupling @ v_cmd[:2]) * h
            pose = pose + arc_displacement(v_true * h, float(pose[2]))
            pose[2] = float(wrap_angle(pose[2]))
            gyro_sum += v_true[2]
        g = (
            gyro_scale * gyro_sum / substeps
            + bias
            + rng.normal(
                0.0,
                math.hypot(rate_noise * math.sqrt(n.imu.bandwidth_hz), n.imu.rate_alias_std_rad_s),
            )
        )
        q_g = n.imu.quantization_rad_s
        g = round(g / q_g) * q_g if q_g > 0 else g
        gyro.append(0.0 if abs(g) <= n.imu.deadband_rad_s else g)  # the firmware's deadband
    return SyntheticRun(
        np.asarray(stamps),
        np.asarray(wheels),
        np.asarray(gyro),
        np.asarray(truth),
        float(bias),
        (float(coupling[0]), float(coupling[1])),
    )
