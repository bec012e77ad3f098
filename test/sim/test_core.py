"""MecanumSim's interface: pose, encoders, twist, IMU, reset, argument checks, load errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mecanum_description.robot import DEFAULT_ROBOT_CONFIG, DEFAULT_XACRO, RobotConfigError
from mecanum_kinematics.odometry import Pose2D
from mecanum_kinematics.ros_convert import yaw_from_quaternion
from mecanum_kinematics.urdf import geometry_from_urdf
from mecanum_sim import MecanumSim, SimError, SimValueError


@pytest.fixture(scope="module")
def sim() -> MecanumSim:
    return MecanumSim.from_config()


def test_default_robot_geometry_comes_from_the_urdf(sim: MecanumSim) -> None:
    assert sim.geometry == geometry_from_urdf(DEFAULT_XACRO)
    assert sim.roller_count == 10


def test_state_readings_have_their_types_and_shapes(sim: MecanumSim) -> None:
    sim.reset(Pose2D(0.5, -0.25, 1.0))
    assert isinstance(sim.pose, Pose2D)
    x, y, yaw = sim.pose
    assert (x, y, yaw) == pytest.approx((0.5, -0.25, 1.0), abs=1e-6)
    assert sim.time_s == 0.0
    assert sim.wheel_positions.shape == (4,) and sim.wheel_velocities.shape == (4,)
    assert sim.body_twist.shape == (3,)
    imu = sim.imu
    assert imu.gyro.shape == (3,) and imu.accel.shape == (3,) and imu.orientation.shape == (4,)
    assert imu.accel[2] == pytest.approx(9.81, abs=0.01)  # specific force at rest
    assert yaw_from_quaternion(*imu.orientation) == pytest.approx(1.0, abs=1e-4)


def test_step_advances_time_and_the_readings_agree(sim: MecanumSim) -> None:
    sim.reset()
    wheels = sim.geometry.wheel_speeds_from_twist((0.0, 0.0, 1.0))
    sim.step(wheels, 1.0)
    assert sim.time_s == pytest.approx(1.0)
    assert sim.body_twist[2] == pytest.approx(1.0, rel=0.03)
    assert sim.imu.gyro[2] == pytest.approx(sim.body_twist[2], rel=0.01)
    np.testing.assert_allclose(sim.wheel_velocities, wheels, rtol=0.01)
    before = sim.wheel_positions
    sim.step(wheels, 1.0)
    # Continuous encoder angles (not wrapped): 5.5 rad/s for 1 s adds 5.5 rad.
    np.testing.assert_allclose(sim.wheel_positions - before, wheels, rtol=0.01)
    assert np.abs(sim.wheel_positions).max() > math.pi


def test_body_twist_is_in_the_body_frame(sim: MecanumSim) -> None:
    sim.reset(Pose2D(0.0, 0.0, math.pi / 2))
    sim.step(sim.geometry.wheel_speeds_from_twist((0.15, 0.0, 0.0)), 1.0)
    assert sim.body_twist[0] == pytest.approx(0.15, rel=0.02)
    assert abs(sim.body_twist[1]) < 0.005
    assert sim.pose.y > 0.12  # heading +y in the world


def test_reset_is_reproducible(sim: MecanumSim) -> None:
    runs = []
    for _ in range(2):
        sim.reset()
        sim.step([3.0, 1.0, -2.0, 4.0], 0.5)
        runs.append((sim.pose, sim.wheel_positions.tolist()))
    assert runs[0] == runs[1]


@pytest.mark.parametrize(
    ("speeds", "seconds"),
    [([1.0, 2.0, 3.0], 0.1), ([1.0, 2.0, float("nan"), 0.0], 0.1), ([0.0] * 4, -1.0)],
)
def test_bad_step_arguments(sim: MecanumSim, speeds: list[float], seconds: float) -> None:
    with pytest.raises(SimValueError):
        sim.step(speeds, seconds)


def test_bad_reset_pose(sim: MecanumSim) -> None:
    with pytest.raises(SimValueError, match="yaw"):
        sim.reset(Pose2D(0.0, 0.0, float("inf")))


def test_timestep_override(sim: MecanumSim) -> None:
    fine = MecanumSim.from_config(timestep_s=0.001)
    assert fine.timestep_s == 0.001 and sim.timestep_s == 0.002
    with pytest.raises(SimValueError):
        MecanumSim.from_config(timestep_s=0.5)


def test_load_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(RobotConfigError, match=r"nope\.yaml"):
        MecanumSim.from_config(tmp_path / "nope.yaml")
    broken = tmp_path / "broken.urdf.xacro"
    broken.write_text("<robot name='r'><link name='base_link'>", encoding="utf-8")
    with pytest.raises(SimError, match=r"broken\.urdf\.xacro"):
        MecanumSim.from_config(xacro_path=broken)
    bad_mass = tmp_path / "bad_mass.urdf.xacro"
    bad_mass.write_text(
        DEFAULT_XACRO.read_text().replace('<mass value="${roller_mass}"/>', '<mass value="-1"/>')
    )
    # xacro resolves the default config relative to the xacro: point it at the real one.
    text = bad_mass.read_text().replace("../config/robot.yaml", str(DEFAULT_ROBOT_CONFIG))
    bad_mass.write_text(text)
    with pytest.raises(SimError, match="MuJoCo") as info:
        MecanumSim.from_config(xacro_path=bad_mass)
    assert "bad_mass.urdf.xacro" in str(info.value)
