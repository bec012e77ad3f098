"""The robot YAML loader: the default file is valid, and every bad field gets one clear error."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from mecanum_description import DEFAULT_ROBOT
from mecanum_description.errors import MecanumError
from mecanum_description.robot import (
    DEFAULT_ROBOT_CONFIG,
    EstimationConfig,
    RobotConfigError,
    load_robot_config,
)


def _write(tmp_path: Path, data: object) -> Path:
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def _default() -> dict:
    return yaml.safe_load(DEFAULT_ROBOT_CONFIG.read_text(encoding="utf-8"))


def test_default_robot_is_the_documented_one() -> None:
    config = load_robot_config()
    assert config.path == DEFAULT_ROBOT_CONFIG
    assert config.wheel.radius_m == 0.04
    assert (config.chassis.lx_m, config.chassis.ly_m) == (0.10, 0.12)
    assert config.servo.stall_torque_nm == 1.4
    # The sim's servo limit is the drive's command limit (XL430 Velocity Limit register).
    assert config.servo.velocity_limit_rad_s == pytest.approx(
        DEFAULT_ROBOT.servo.velocity_limit_rad_s, rel=1e-4
    )
    assert config.servo.no_load_speed_rad_s == pytest.approx(57 * 2 * 3.14159265 / 60, rel=1e-4)
    # The thesis's V_max fits under the servo's velocity limit with this wheel.
    assert 0.22 / config.wheel.radius_m < config.servo.velocity_limit_rad_s


def test_every_number_in_the_default_yaml_has_a_reason_comment() -> None:
    lines = DEFAULT_ROBOT_CONFIG.read_text(encoding="utf-8").splitlines()
    for i, line in enumerate(lines):
        stripped = line.strip()
        if not stripped or stripped.startswith("#") or stripped.endswith(":"):
            continue
        has_inline = "#" in line
        has_above = i > 0 and lines[i - 1].strip().startswith("#")
        # A value line is explained inline, just above, or by the comment block it continues.
        block = any(lines[j].strip().startswith("#") for j in range(max(0, i - 4), i))
        assert has_inline or has_above or block, f"line {i + 1} has no reason: {line!r}"


@pytest.mark.parametrize(
    ("section", "key", "value", "match"),
    [
        ("wheel", "radius_m", None, "wheel.radius_m' is missing"),
        ("wheel", "radius_m", "big", "wheel.radius_m' must be a number"),
        ("wheel", "radius_m", -0.04, r"wheel.radius_m' = -0.04 is outside"),
        ("rollers", "count", 2.5, "rollers.count' must be an integer"),
        ("rollers", "radius_m", 0.05, "rollers.radius_m' must be below wheel.radius_m"),
        ("simulation", "cone", "round", "simulation.cone' = 'round' is not one of"),
        ("imu", "xyz_m", [0, 0], "imu.xyz_m' must be 3 finite numbers"),
        ("chassis", "plate_width_m", 0.3, "plates overlap the wheels"),
        ("odometry", "wheel_radius_scale", [1, 1, 1], "wheel_radius_scale' must be 4 numbers"),
        ("odometry", "wheel_radius_scale", [1, 1, 1, 1.5], r"must be 4 numbers in \[0.9, 1.1\]"),
        ("estimation", "slip_fraction", [0.01, 0.01], "must be one number or 3 numbers"),
        ("estimation", "slip_correlation_s", [0.5, 0.5, 0.0], r"3 numbers \(x, y, yaw\)"),
        ("estimation", "slip_per_accel_s", -0.01, "is outside"),
        ("estimation", "heading_coupling_std_rad_m", [0.01], r"must be 2 numbers \(x, y\)"),
    ],
)
def test_a_bad_field_gives_one_error_naming_the_field_and_the_file(
    tmp_path: Path, section: str, key: str, value: object, match: str
) -> None:
    data = _default()
    if value is None:
        del data[section][key]
    else:
        data[section][key] = value
    path = _write(tmp_path, data)
    with pytest.raises(RobotConfigError, match=match) as info:
        load_robot_config(path)
    assert str(path) in str(info.value)
    assert isinstance(info.value, MecanumError) and isinstance(info.value, ValueError)


def test_identified_per_wheel_radii_are_read_from_the_odometry_section(tmp_path: Path) -> None:
    assert load_robot_config().odometry.wheel_radius_scale == (1.0, 1.0, 1.0, 1.0)
    data = _default()
    data["odometry"]["wheel_radius_scale"] = [1.004, 0.998, 1.0, 0.995]
    config = load_robot_config(_write(tmp_path, data))
    assert config.odometry.wheel_radius_scale == (1.004, 0.998, 1.0, 0.995)


def test_slip_figures_are_per_axis_or_one_for_all(tmp_path: Path) -> None:
    packaged = load_robot_config().estimation
    assert packaged.slip_fraction[2] < packaged.slip_fraction[0]  # the fit: yaw slips least
    assert packaged.gyro_rate_alias_std_rad_s > 0.0
    data = _default()
    data["estimation"]["slip_fraction"] = 0.01
    data["estimation"]["slip_correlation_s"] = [0.5, 0.4, 2.0]
    del data["estimation"]["gyro_rate_alias_std_rad_s"]  # optional: an older robot file
    del data["estimation"]["heading_coupling_std_rad_m"]  # the same
    e = load_robot_config(_write(tmp_path, data)).estimation
    assert e.slip_fraction == (0.01, 0.01, 0.01)
    assert e.slip_correlation_s == (0.5, 0.4, 2.0)
    assert e.gyro_rate_alias_std_rad_s == 0.0
    assert e.heading_coupling_std_rad_m == (0.0, 0.0)
    assert packaged.heading_coupling_std_rad_m == EstimationConfig().heading_coupling_std_rad_m


def test_missing_section_and_unreadable_files(tmp_path: Path) -> None:
    data = _default()
    del data["servo"]
    with pytest.raises(RobotConfigError, match="'servo' is missing"):
        load_robot_config(_write(tmp_path, data))
    with pytest.raises(RobotConfigError, match="cannot read robot config"):
        load_robot_config(tmp_path / "nope.yaml")
    broken = tmp_path / "broken.yaml"
    broken.write_text("wheel: [unclosed", encoding="utf-8")
    with pytest.raises(RobotConfigError, match="not valid YAML"):
        load_robot_config(broken)


def test_config_is_frozen() -> None:
    config = load_robot_config()
    with pytest.raises(AttributeError):
        config.wheel.radius_m = 1.0  # type: ignore[misc]
