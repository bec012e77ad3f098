"""``mecanum-bringup calibrate``: odometry factors measured in MuJoCo, stored in the robot YAML."""

from __future__ import annotations

import math
import shutil
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pytest

from mecanum_bringup.calibrate import calibrate_odometry, write_odometry_section
from mecanum_bringup.run_plan import SimRunOptions, sim_node_parameters
from mecanum_bringup.runner_cli import main
from mecanum_description.robot import (
    DEFAULT_ROBOT_CONFIG,
    OdometryConfig,
    RobotConfigError,
    load_robot_config,
)
from mecanum_kinematics import MecanumGeometry, WheelOdometry
from mecanum_kinematics.odometry import OdometryCalibration
from mecanum_sim import MecanumSim
from mecanum_sim.stepper import SIM_PARAMS


@pytest.fixture(scope="module")
def sim() -> MecanumSim:
    return MecanumSim.from_config()


def test_factors_correct_the_simulated_wheels_odometry(sim: MecanumSim) -> None:
    result = calibrate_odometry(sim, seconds=3.0)
    c = result.calibration
    # The simulated rollers make plain odometry over-count sideways motion and turning.
    assert 0.95 < c.scale_y < 0.995
    assert 0.98 < c.scale_yaw < 0.9995
    assert 0.99 < c.scale_x < 1.01
    # A diagonal drive the calibration never saw (two wheels only): calibrated odometry lands
    # nearer where the robot went (per-axis factors are not the whole story: 4.4 -> 1.5 mm).
    twist = np.array([0.1, 0.1, 0.0])
    wheels = sim.geometry.wheel_speeds_from_twist(twist)
    sim.reset()
    plain = WheelOdometry(sim.geometry)
    calibrated = WheelOdometry(sim.geometry, calibration=c)
    sim.step(wheels, 0.5)
    start = sim.pose
    for k in range(201):
        if k:
            sim.step(wheels, 0.02)
        plain.update(sim.wheel_positions, 0.02 * k)
        calibrated.update(sim.wheel_positions, 0.02 * k)
    true_dx, true_dy = sim.pose.x - start.x, sim.pose.y - start.y
    calibrated_error = math.hypot(calibrated.pose.x - true_dx, calibrated.pose.y - true_dy)
    plain_error = math.hypot(plain.pose.x - true_dx, plain.pose.y - true_dy)
    assert calibrated_error < 0.5 * plain_error


def test_the_default_robot_yaml_holds_the_measured_factors(sim: MecanumSim) -> None:
    measured = calibrate_odometry(sim).calibration
    stored = load_robot_config().odometry
    for axis in ("scale_x", "scale_y", "scale_yaw"):
        assert getattr(stored, axis) == pytest.approx(getattr(measured, axis), abs=2e-3), (
            f"robot.yaml odometry.{axis} is out of date: run mecanum-bringup calibrate --write"
        )


def test_write_replaces_the_section_and_keeps_the_rest(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    shutil.copy(DEFAULT_ROBOT_CONFIG, path)
    when = datetime(2026, 1, 2, 3, 4, tzinfo=timezone.utc)
    write_odometry_section(path, OdometryCalibration(1.01, 0.98, 0.99), when=when)
    write_odometry_section(path, OdometryCalibration(1.02, 0.97, 0.995), when=when)
    text = path.read_text(encoding="utf-8")
    assert text.count("odometry:") == 1
    assert "calibrate --write` on 2026-01-02 03:04 UTC" in text
    config = load_robot_config(path)
    assert config.odometry == OdometryConfig(1.02, 0.97, 0.995)
    assert config.chassis == load_robot_config().chassis
    assert config.servo == load_robot_config().servo


def test_section_is_optional_and_checked(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    text = DEFAULT_ROBOT_CONFIG.read_text(encoding="utf-8")
    path.write_text(text[: text.index("# Wheel odometry calibration")], encoding="utf-8")
    assert load_robot_config(path).odometry == OdometryConfig(1.0, 1.0, 1.0)
    write_odometry_section(path, OdometryCalibration(1.0, 0.98, 1.0))
    path.write_text(path.read_text().replace("scale_y: 0.98000", "scale_y: 2.0"))
    with pytest.raises(RobotConfigError, match=r"odometry.scale_y' = 2.0 is outside \[0.5, 1.5\]"):
        load_robot_config(path)


def test_runs_pass_the_factors_and_the_gyro_heading_to_the_drive() -> None:
    robot = load_robot_config()
    calibration = OdometryCalibration(1.01, 0.98, 0.99)
    geometry = MecanumGeometry(robot.wheel.radius_m, robot.chassis.lx_m, robot.chassis.ly_m)
    params = sim_node_parameters(
        SimRunOptions(),
        geometry,
        max_wheel_speed_rad_s=5.9,
        sim_specs=SIM_PARAMS,
        odometry_calibration=calibration,
    )
    drive = params["mecanum_drive"]
    assert (drive["odom_scale_x"], drive["odom_scale_y"], drive["odom_scale_yaw"]) == (
        1.01,
        0.98,
        0.99,
    )
    assert drive["use_imu_heading"] is True
    assert drive["imu_heading"] == "orientation"


def test_command_prints_and_writes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "robot.yaml"
    text = DEFAULT_ROBOT_CONFIG.read_text(encoding="utf-8")
    path.write_text(text[: text.index("# Wheel odometry calibration")], encoding="utf-8")
    assert main(["calibrate", "--config", str(path), "--seconds", "1", "--write"]) == 0
    out = capsys.readouterr().out
    assert "sideways" in out and "odometry factors: scale_x" in out
    assert load_robot_config(path).odometry.scale_y < 1.0
    assert main(["calibrate", "--config", str(path), "--speed", "-1"]) == 1
    err = capsys.readouterr().err
    assert err.strip() == "error: calibration speed must be > 0, got -1.0"
