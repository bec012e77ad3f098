"""Hidden twins: run the excitation on a seeded plant in-process and identify it.

Pure (MuJoCo, numpy; no rclpy): the validation of :mod:`mecanum_bringup.identify` in
``bench/identify.py`` and its test. The plant runs the realistic chain (link latency, servo
registers and lag, IMU model) exactly as the ``mecanum_sim`` node does; the host side is the
excitation's feed-forward through the nominal inverse kinematics, one command per state, in
lockstep. The recorded series are what a bag of the same run holds.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mecanum_bringup.identify import IdentifyInputs, IdentifyResult, Series, identify
from mecanum_description.realism import PlantDraw, Realism, RealismProfile
from mecanum_kinematics.drive import JOINT_NAMES_DEFAULT
from mecanum_sim.stepper import SimStepper, build_sim
from mecanum_trajectory.excitation import Excitation

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TwinRun:
    """One excitation run on one plant, and what identification made of it."""

    plant: PlantDraw
    profile: RealismProfile
    nominal_radius_m: float
    nominal_lx_plus_ly_m: float
    mean_command_latency_s: float
    true_gyro_bias_rad_s: float
    result: IdentifyResult


def run_excitation(
    config_file: str | Path | None = None,
    *,
    seed: int | None,
    plant: PlantDraw | None = None,
    period_s: float = 0.01,
) -> tuple[IdentifyInputs, SimStepper, float]:
    """Drive the excitation open loop on the plant drawn with ``seed``; record its series.

    Returns:
        The recorded inputs for :func:`identify`, the stepper (its chain holds the plant) and
        the mean true gyro z bias over the run, rad/s.
    """
    sim, chain = build_sim(config_file, realism=Realism.REALISTIC, seed=seed, plant=plant)
    assert chain is not None
    stepper = SimStepper(
        sim, period_s=period_s, cmd_timeout_s=0.5, joint_names=JOINT_NAMES_DEFAULT, chain=chain
    )
    stepper.reset(sim.pose)
    geometry = sim.geometry
    trajectory = Excitation()
    steps = int(trajectory.duration_s / period_s)
    n = steps + 1
    t = np.empty(n)
    q, w, cmd = np.empty((n, 4)), np.empty((n, 4)), np.zeros((n, 4))
    pose, twist, gyro = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 1))
    bias = np.empty(n)
    # The host's commands: the excitation's feed-forward at every state time (one call).
    reference = trajectory.sample(np.arange(n) * period_s).body_twist
    feed_forward = np.array([geometry.wheel_speeds_from_twist(v) for v in reference])
    for k in range(n):
        s = stepper.state()
        t[k] = s.time_s
        q[k], w[k] = s.wheel_positions, s.wheel_velocities
        pose[k], twist[k] = s.pose, s.body_twist
        gyro[k, 0] = s.imu.gyro[2]
        bias[k] = chain.imu.bias_rad_s[2]
        if k == steps:
            break
        cmd[k] = feed_forward[k]
        stepper.on_command(JOINT_NAMES_DEFAULT, cmd[k].tolist(), s.time_s)
        stepper.advance()
    inputs = IdentifyInputs(
        joint_positions=Series(t, q),
        joint_velocities=Series(t, w),
        commands=Series(t[:-1], cmd[:-1]),
        reference_pose=Series(t, pose),
        reference_twist=Series(t, twist),
        gyro_z=Series(t, gyro),
        nominal_radius_m=geometry.wheel_radius,
        nominal_lx_plus_ly_m=geometry.lx + geometry.ly,
    )
    return inputs, stepper, float(np.mean(bias))


def identify_twin(
    config_file: str | Path | None = None, *, seed: int | None, plant: PlantDraw | None = None
) -> TwinRun:
    """Run the excitation on the plant of ``seed`` (or ``plant``) and identify it."""
    inputs, stepper, bias = run_excitation(config_file, seed=seed, plant=plant)
    chain = stepper.chain
    assert chain is not None
    return TwinRun(
        plant=chain.plant,
        profile=chain.profile,
        nominal_radius_m=inputs.nominal_radius_m,
        nominal_lx_plus_ly_m=inputs.nominal_lx_plus_ly_m,
        mean_command_latency_s=chain.mean_command_latency_s,
        true_gyro_bias_rad_s=bias,
        result=identify(inputs),
    )


__all__ = ["TwinRun", "identify_twin", "run_excitation"]
