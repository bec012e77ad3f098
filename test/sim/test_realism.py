"""The realistic profile: seeded robots as built, the IMU, servo-register and link models."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mecanum_description.realism import (
    LinkProfile,
    PlantDraw,
    Realism,
    RealismError,
    RealismProfile,
    draw_plant,
    nominal_plant,
    profile_from_mapping,
)
from mecanum_description.robot import load_realism_profile
from mecanum_kinematics.drive import JOINT_NAMES_DEFAULT
from mecanum_sim.core import MecanumSim
from mecanum_sim.realism import (
    ImuModel,
    LinkModel,
    noise_rng,
    quantize_goal_velocity,
    quantize_servo_state,
)
from mecanum_sim.realistic import RealisticChain
from mecanum_sim.stepper import SimStepper, build_sim

PROFILE = RealismProfile()


def test_robot_yaml_has_a_realism_section_with_the_data_sheet_figures() -> None:
    profile = load_realism_profile(None)
    assert profile.servo.position_ticks_per_rev == 4096
    assert profile.servo.velocity_unit_rpm == pytest.approx(0.229)
    assert profile.imu.gyro_range_deg_s == 2000.0
    assert profile.imu.gyro_deadband_lsb == 3
    # 2000 deg/s over 32768 LSB.
    assert profile.imu.gyro_lsb_rad_s == pytest.approx(math.radians(2000.0 / 32768.0))


def test_bad_realism_fields_are_named() -> None:
    with pytest.raises(RealismError, match=r"realism\.imu\.gyro_noise"):
        profile_from_mapping({"imu": {"gyro_noise_density_deg_s_rt_hz": -1.0}})
    with pytest.raises(RealismError, match=r"realism\.link\.latency_s is not a known field"):
        profile_from_mapping({"link": {"latency_s": 0.01}})
    with pytest.raises(RealismError, match=r"realism\.camera is not a known section"):
        profile_from_mapping({"camera": {}})
    with pytest.raises(RealismError, match="missed_cycle_probability"):
        profile_from_mapping({"link": {"missed_cycle_probability": 1.0}})


def test_a_seed_draws_one_robot_within_the_tolerances_reproducibly() -> None:
    a, b, c = draw_plant(PROFILE, 7), draw_plant(PROFILE, 7), draw_plant(PROFILE, 8)
    assert a == b
    assert a != c
    t = PROFILE.tolerances
    for plant in (draw_plant(PROFILE, s) for s in range(50)):
        assert all(abs(k - 1.0) <= t.wheel_radius_rel for k in plant.wheel_radius_scale)
        assert abs(plant.lx_offset_m) <= t.lx_m
        assert abs(plant.ly_offset_m) <= t.ly_m
        assert abs(plant.mass_scale - 1.0) <= t.mass_rel
        assert max(abs(v) for v in plant.com_offset_m) <= t.com_offset_m
    spread = np.std([draw_plant(PROFILE, s).wheel_radius_scale for s in range(200)])
    assert spread == pytest.approx(t.wheel_radius_rel / math.sqrt(3.0), rel=0.15)  # uniform


def test_no_seed_is_the_nominal_robot() -> None:
    plant = draw_plant(PROFILE, None)
    assert plant == nominal_plant(PROFILE)
    assert plant.is_nominal_build
    assert plant.command_latency_s == PROFILE.link.command_latency_s
    assert plant.to_dict()["wheel_radius_scale"] == [1.0, 1.0, 1.0, 1.0]


def test_servo_registers_quantise_position_and_velocity() -> None:
    pos, vel = quantize_servo_state(
        [0.001, 1.0, -2.5, 100.0], [0.01, 0.013, -3.0, 5.5], PROFILE.servo
    )
    tick = 2.0 * math.pi / 4096.0
    unit = 0.229 * 2.0 * math.pi / 60.0
    np.testing.assert_allclose(pos / tick, np.round(pos / tick), atol=1e-9)
    np.testing.assert_allclose(vel / unit, np.round(vel / unit), atol=1e-9)
    assert vel[0] == 0.0 and vel[1] == pytest.approx(unit)  # 0.01 rad/s is under half a unit
    assert np.max(np.abs(pos - [0.001, 1.0, -2.5, 100.0])) <= tick / 2.0
    goal = quantize_goal_velocity([3.0], PROFILE.servo)
    assert goal[0] == pytest.approx(round(3.0 / unit) * unit)


def _imu(plant: PlantDraw, seed: int = 0) -> ImuModel:
    return ImuModel(PROFILE.imu, plant, noise_rng(seed))


def test_imu_at_rest_reads_zero_under_the_firmware_dead_band() -> None:
    imu = _imu(replace(nominal_plant(PROFILE), gyro_bias_rad_s=(0.0, 0.0, 0.0005)))
    gyros = [imu.read(0.01 * k, [0, 0, 0], [0, 0, 9.81], [0, 0, 0, 1])[0] for k in range(500)]
    # 0.0005 rad/s is half an LSB; the noise (about 1.3 LSB) rarely passes 3 LSB.
    assert np.mean(np.abs(gyros) > 0) < 0.1


def test_imu_noise_scale_bias_and_yaw_drift() -> None:
    bias = 10 * PROFILE.imu.gyro_lsb_rad_s  # above the dead band
    plant = replace(nominal_plant(PROFILE), gyro_bias_rad_s=(0.0, 0.0, bias), gyro_scale=1.01)
    imu = _imu(plant)
    rate = 0.5
    samples = np.array(
        [imu.read(0.01 * k, [0, 0, rate], [0, 0, 9.81], [0, 0, 0, 1])[0][2] for k in range(2000)]
    )
    assert np.mean(samples) == pytest.approx(1.01 * rate + bias * 0.999, abs=2e-4)
    expected_noise = PROFILE.imu.gyro_noise_std_rad_s
    assert np.std(samples) == pytest.approx(expected_noise, rel=0.2)
    # Reported values are whole firmware LSB.
    lsb = samples / PROFILE.imu.gyro_reported_rad_s_per_lsb
    np.testing.assert_allclose(lsb, np.round(lsb), atol=1e-6)
    # Standing still with the true orientation fixed, the reported yaw drifts with the bias.
    imu = _imu(replace(plant, gyro_scale=1.0))
    for k in range(1001):
        _, _, q = imu.read(0.01 * k, [0, 0, 0], [0, 0, 9.81], [0, 0, 0, 1])
    yaw = 2.0 * math.atan2(q[2], q[3])
    assert yaw == pytest.approx(bias * 0.999 * 10.0, rel=0.05)


def test_link_latency_jitter_and_missed_cycles() -> None:
    profile = LinkProfile(
        command_latency_s=0.004, command_jitter_s=0.004, missed_cycle_probability=0.05
    )
    plant = replace(nominal_plant(PROFILE), command_latency_s=0.004)
    link = LinkModel(profile, plant, noise_rng(3))
    cycles = [link.next_cycle() for _ in range(4000)]
    delays = np.array([c.command_delay_s for c in cycles])
    assert delays.min() >= 0.004 and delays.max() <= 0.008
    assert delays.mean() == pytest.approx(link.mean_command_latency_s, abs=2e-4)
    assert np.mean([c.missed for c in cycles]) == pytest.approx(0.05, abs=0.015)


@pytest.fixture(scope="module")
def sim() -> MecanumSim:
    return MecanumSim.from_config()


def test_a_command_moves_the_wheels_only_after_the_link_latency(sim: MecanumSim) -> None:
    profile = replace(
        PROFILE,
        link=LinkProfile(
            command_latency_s=0.006, command_jitter_s=0.0, missed_cycle_probability=0.0
        ),
    )
    plant = replace(nominal_plant(profile), command_latency_s=0.006)
    chain = RealisticChain(profile, plant, seed=0, timestep_s=sim.timestep_s)
    sim.reset()
    chain.reset()
    speeds = []
    for _ in range(6):  # 2 ms steps through the chain's own loop
        chain.advance(sim, np.full(4, 3.0), sim.timestep_s)
        speeds.append(float(np.mean(sim.wheel_velocities)))
    assert max(abs(v) for v in speeds[:2]) < 0.05  # before 6 ms: still at rest
    assert speeds[-1] > 0.2


def _run(seed: int | None, steps: int = 60) -> list[np.ndarray]:
    sim, chain = build_sim(None, realism=Realism.REALISTIC, seed=seed)
    stepper = SimStepper(
        sim, period_s=0.01, cmd_timeout_s=0.5, joint_names=JOINT_NAMES_DEFAULT, chain=chain
    )
    stepper.reset(sim.pose)
    out = []
    for _ in range(steps):
        stepper.on_command(JOINT_NAMES_DEFAULT, [3.0, 3.0, 3.0, 3.0], stepper.time_s)
        stepper.advance()
        s = stepper.state()
        out.append(np.concatenate([s.wheel_positions, s.wheel_velocities, s.imu.gyro, s.pose]))
    return out


def test_realistic_runs_are_reproducible_from_the_seed() -> None:
    a, b, c = _run(5), _run(5), _run(6)
    np.testing.assert_array_equal(np.array(a), np.array(b))
    assert not np.array_equal(np.array(a), np.array(c))
    tick = 2.0 * math.pi / 4096.0
    positions = np.array(a)[:, :4]
    np.testing.assert_allclose(positions / tick, np.round(positions / tick), atol=1e-9)


def test_ideal_build_has_no_chain() -> None:
    sim, chain = build_sim(None)
    assert chain is None
    assert isinstance(sim, MecanumSim)


def test_a_plant_with_larger_wheels_rolls_farther(sim: MecanumSim) -> None:
    big = MecanumSim.from_config(
        plant=replace(nominal_plant(PROFILE), wheel_radius_scale=(1.015,) * 4)
    )
    for s in (sim, big):
        s.reset()
        s.step([3.0, 3.0, 3.0, 3.0], 3.0)
    assert big.pose.x / sim.pose.x == pytest.approx(1.015, abs=0.001)
    assert big.geometry == sim.geometry  # the belief stays the described robot


def test_a_bad_realism_field_fails_when_the_robot_yaml_is_loaded(tmp_path: Path) -> None:
    from mecanum_description.robot import DEFAULT_ROBOT_CONFIG, load_robot_config  # noqa: PLC0415

    text = DEFAULT_ROBOT_CONFIG.read_text(encoding="utf-8")
    bad = tmp_path / "robot.yaml"
    bad.write_text(text.replace("wheel_radius_rel: 0.01", "wheel_radius_rel: -0.01"), "utf-8")
    with pytest.raises(RealismError, match=r"robot\.yaml: realism\.tolerances\.wheel_radius_rel"):
        load_robot_config(bad)
    assert load_robot_config(None).realism == load_realism_profile(None)


def _forward_accel(quat_xyzw: np.ndarray, accel: np.ndarray) -> float:
    """Body-x acceleration with gravity removed through the orientation, m/s^2."""
    x, y, z, w = quat_xyzw
    # Gravity's direction in the body frame: the third row of the body-to-world rotation.
    gravity_body = 9.80665 * np.array(
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]
    )
    return float((accel - gravity_body)[0])


@pytest.mark.parametrize("realism", [Realism.IDEAL, Realism.REALISTIC])
def test_the_accelerometer_integrates_to_the_change_of_speed(realism: Realism) -> None:
    """A speed ramp to 0.2 m/s and a hold: the readings at 100 Hz sum to the speed reached.

    What check-wiring measures the wheel radius with. MuJoCo's own accelerometer, sampled at
    the state rate, is off by 3-10 % here (the implicit integrator's qacc and roller impulses).
    """
    sim, chain = build_sim(None, realism=realism, seed=3)
    speeds = sim.geometry.wheel_speeds_from_twist((0.2, 0.0, 0.0))
    period_s, integral_m_s = 0.01, 0.0
    for k in range(70):
        command = speeds * min(1.0, (k + 1) / 30)
        if chain is None:
            sim.step(command, period_s)
            imu = sim.imu
        else:
            chain.advance(sim, command, period_s)
            imu = chain.observation(sim).imu
        integral_m_s += _forward_accel(imu.orientation, imu.accel) * period_s
    tolerance = 0.002 if chain is None else 0.005  # the realistic chip's noise: ~1.5 mm/s
    assert integral_m_s == pytest.approx(sim.body_twist[0], abs=tolerance)
