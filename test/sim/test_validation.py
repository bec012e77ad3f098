"""The simulated robot moves as the kinematics say (each test is a real MuJoCo simulation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanum_kinematics.frames import wrap_angle
from mecanum_kinematics.odometry import Pose2D
from mecanum_sim import MecanumSim

SPIN_UP_S = 0.3


@pytest.fixture(scope="module")
def sim() -> MecanumSim:
    return MecanumSim.from_config()


def _drive(sim: MecanumSim, twist: tuple[float, float, float], seconds: float) -> np.ndarray:
    """Body-frame displacement (dx, dy, dyaw) over ``seconds`` after a spin-up, from rest."""
    sim.reset()
    wheels = sim.geometry.wheel_speeds_from_twist(twist)
    sim.step(wheels, SPIN_UP_S)
    start = sim.pose
    turned, previous = 0.0, start.yaw
    for _ in range(round(seconds / 0.1)):  # heading unwrapped in steps well under half a turn
        sim.step(wheels, 0.1)
        turned += float(wrap_angle(sim.pose.yaw - previous))
        previous = sim.pose.yaw
    end = sim.pose
    c, s = math.cos(start.yaw), math.sin(start.yaw)
    dx, dy = end.x - start.x, end.y - start.y
    return np.array([c * dx + s * dy, -s * dx + c * dy, turned])


@pytest.mark.parametrize(
    ("name", "twist"),
    [
        ("forward", (0.15, 0.0, 0.0)),
        ("strafe left", (0.0, 0.15, 0.0)),
        ("strafe right", (0.0, -0.12, 0.0)),
        ("diagonal", (0.1, 0.1, 0.0)),
    ],
)
def test_translation_matches_the_kinematics_within_3_percent(
    sim: MecanumSim, name: str, twist: tuple[float, float, float]
) -> None:
    moved = _drive(sim, twist, 5.0)
    expected = np.array(twist[:2]) * 5.0
    error = np.linalg.norm(moved[:2] - expected) / np.linalg.norm(expected)
    assert error < 0.03, f"{name}: moved {moved}, expected {expected}"
    assert abs(moved[2]) < math.radians(2.0), f"{name}: turned {math.degrees(moved[2]):.2f} deg"


def test_rotation_in_place_matches_the_kinematics_within_3_percent(sim: MecanumSim) -> None:
    moved = _drive(sim, (0.0, 0.0, 1.0), 5.0)
    assert moved[2] == pytest.approx(5.0, rel=0.03)
    assert math.hypot(sim.pose.x, sim.pose.y) < 0.01  # stayed in place


def test_signs_of_every_wheel_follow_the_x_arrangement(sim: MecanumSim) -> None:
    # Strafe left turns FL and RR backwards; the robot must really go to +y.
    moved = _drive(sim, (0.0, 0.1, 0.0), 1.0)
    assert moved[1] > 0.09
    assert np.sign(sim.wheel_velocities).tolist() == [-1, 1, 1, -1]


def test_commanded_half_turn_ends_within_2_degrees(sim: MecanumSim) -> None:
    sim.reset()
    wz = 1.0
    duration = math.pi / wz
    wheels = sim.geometry.wheel_speeds_from_twist((0.0, 0.0, wz))
    sim.step(wheels, duration)
    sim.step(np.zeros(4), 1.0)  # stop and settle
    assert abs(float(wrap_angle(sim.pose.yaw - math.pi))) < math.radians(2.0)


def test_standing_still_drifts_less_than_1_mm_in_10_s(sim: MecanumSim) -> None:
    sim.reset(Pose2D(0.3, -0.2, 0.7))
    start = sim.pose
    sim.step(np.zeros(4), 10.0)
    end = sim.pose
    assert math.hypot(end.x - start.x, end.y - start.y) < 1e-3
    assert abs(end.yaw - start.yaw) < 1e-3


def test_chassis_height_ripple_while_rolling_is_below_half_a_millimetre(sim: MecanumSim) -> None:
    sim.reset()
    wheels = sim.geometry.wheel_speeds_from_twist((0.15, 0.0, 0.0))
    sim.step(wheels, SPIN_UP_S)
    heights = []
    for _ in range(300):
        sim.step(wheels, 0.01)
        heights.append(sim.height_m)
    assert max(heights) - min(heights) < 0.5e-3


def test_effective_rolling_radius_equals_the_kinematic_radius_within_1_percent(
    sim: MecanumSim,
) -> None:
    sim.reset()
    sim.step(np.full(4, 4.0), SPIN_UP_S)
    x0, q0 = sim.pose.x, sim.wheel_positions.mean()
    sim.step(np.full(4, 4.0), 4.0)
    radius = (sim.pose.x - x0) / (sim.wheel_positions.mean() - q0)
    assert radius == pytest.approx(sim.geometry.wheel_radius, rel=0.01)


@pytest.mark.parametrize("speed", [3.0, 5.0, -6.0])
def test_a_hard_stop_comes_to_rest_and_stays_there(sim: MecanumSim, speed: float) -> None:
    sim.reset()
    sim.step(np.full(4, speed), 0.5)
    sim.step(np.zeros(4), 1.0)  # the chassis may pitch and rock on the hard stop
    assert np.abs(sim.wheel_velocities).max() < 0.01
    start = sim.pose
    sim.step(np.zeros(4), 3.0)
    assert math.hypot(sim.pose.x - start.x, sim.pose.y - start.y) < 1e-3


def test_servo_saturates_on_its_speed_torque_line(sim: MecanumSim) -> None:
    # Commanded far beyond (clamped to the Velocity Limit register, 6.35 rad/s), the wheels
    # reach the no-load speed (57 rpm = 5.97 rad/s) and no more: torque runs out first.
    sim.reset()
    sim.step(np.full(4, 100.0), 1.0)
    no_load = sim.config.servo.no_load_speed_rad_s
    np.testing.assert_allclose(sim.wheel_velocities, no_load, rtol=0.01)
    sim.step(np.full(4, -100.0), 1.0)
    np.testing.assert_allclose(sim.wheel_velocities, -no_load, rtol=0.01)
    # Within reach, the command is tracked exactly.
    sim.step(np.full(4, 5.5), 1.0)
    np.testing.assert_allclose(sim.wheel_velocities, 5.5, rtol=0.005)
