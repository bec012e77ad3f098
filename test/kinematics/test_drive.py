"""DriveCore: limits, refusals of bad commands, and the command time-out."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mecanum_description import DEFAULT_ROBOT
from mecanum_kinematics import MecanumGeometry, ParameterError
from mecanum_kinematics.drive import (
    DRIVE_PARAMS,
    CommandVerdict,
    DriveConfig,
    DriveCore,
    build_odometry,
)
from mecanum_kinematics.fusion import FusedOdometry
from mecanum_kinematics.heading import GyroIntegrator, GyroWheelOdometry, ImuYawTrack
from mecanum_kinematics.odometry import Pose2D, WheelOdometry
from mecanum_kinematics.params import validate_all

G = MecanumGeometry(0.04, 0.10, 0.12)


CONFIG = DriveConfig.for_geometry(G)


def core() -> DriveCore:
    return DriveCore(CONFIG)


def test_default_wheel_limit_is_the_xl430_velocity_limit() -> None:
    assert pytest.approx(265 * 0.229 * 2 * math.pi / 60) == DEFAULT_ROBOT.servo.velocity_limit_rad_s
    assert pytest.approx(6.355, abs=1e-3) == DEFAULT_ROBOT.servo.velocity_limit_rad_s


def test_command_inside_limits_passes_through() -> None:
    c = core()
    assert c.on_twist([0.1, -0.05, 0.3], now_s=1.0) is CommandVerdict.ACCEPTED
    cmd = c.command(1.1)
    np.testing.assert_allclose(cmd.wheel_speeds_rad_s, G.wheel_speeds_from_twist([0.1, -0.05, 0.3]))
    assert not cmd.timed_out
    assert cmd.stamp_s == 1.0


def test_stamp_of_the_command_is_kept() -> None:
    c = core()
    c.on_twist([0.1, 0.0, 0.0], now_s=5.0, stamp_s=4.98)
    assert c.command(5.01).stamp_s == 4.98


def test_time_out_gives_zeros() -> None:
    c = core()
    c.on_twist([0.2, 0.0, 0.0], now_s=1.0)
    assert not c.command(1.5).timed_out
    late = c.command(1.5001)
    assert late.timed_out
    np.testing.assert_array_equal(late.wheel_speeds_rad_s, np.zeros(4))


def test_no_command_yet_and_clock_going_back_give_zeros() -> None:
    c = core()
    assert c.command(0.0).timed_out
    c.on_twist([0.2, 0.0, 0.0], now_s=10.0)
    assert c.command(3.0).timed_out  # simulation reset: the clock jumped back


@pytest.mark.parametrize(
    ("twist", "verdict"),
    [
        ([math.nan, 0.0, 0.0], CommandVerdict.REJECTED_NON_FINITE),
        ([0.0, math.inf, 0.0], CommandVerdict.REJECTED_NON_FINITE),
        ([0.0, 0.0, -math.inf], CommandVerdict.REJECTED_NON_FINITE),
        ([1e308, 0.0, 0.0], CommandVerdict.REJECTED_ABSURD),
        ([0.0, 0.0, 1001.0], CommandVerdict.REJECTED_ABSURD),
    ],
)
def test_bad_commands_are_refused_and_count_as_no_command(
    twist: list[float], verdict: CommandVerdict
) -> None:
    c = core()
    assert c.on_twist(twist, now_s=0.0) is verdict
    assert c.rejected_count == 1
    assert c.command(0.01).timed_out
    # A refused command does not replace a good one, and does not extend its time-out.
    c.on_twist([0.1, 0.0, 0.0], now_s=1.0)
    c.on_twist(twist, now_s=1.4)
    assert not c.command(1.45).timed_out
    assert c.command(1.6).timed_out


component = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e3, max_value=1e3),
    st.floats(min_value=-1e-300, max_value=1e-300),
)


@settings(max_examples=1000)
@given(vx=component, vy=component, wz=component)
def test_wheels_always_finite_and_within_limits(vx: float, vy: float, wz: float) -> None:
    c = core()
    c.on_twist([vx, vy, wz], now_s=0.0)
    w = c.command(0.0).wheel_speeds_rad_s
    assert np.all(np.isfinite(w))
    assert np.max(np.abs(w)) <= DEFAULT_ROBOT.servo.velocity_limit_rad_s
    twist = G.twist_from_wheel_speeds(w)
    assert math.hypot(twist[0], twist[1]) <= 0.22 * (1 + 1e-9)
    assert abs(twist[2]) <= 2.84 * (1 + 1e-9)


def test_config_from_parameter_values() -> None:
    config = DriveConfig.from_values({"wheel_radius": 0.05, "cmd_timeout": 1, "initial_yaw": 0.5})
    assert config.geometry == MecanumGeometry(0.05, 0.10, 0.12)
    assert config.cmd_timeout_s == 1.0
    assert isinstance(config.cmd_timeout_s, float)
    assert config.initial_pose == Pose2D(0.0, 0.0, 0.5)
    assert config.joint_names == (
        "wheel_fl_joint",
        "wheel_fr_joint",
        "wheel_rl_joint",
        "wheel_rr_joint",
    )
    assert DriveConfig.from_values(config.as_values()) == config


def test_per_wheel_radii_reach_the_geometry_and_bad_ones_are_refused() -> None:
    config = DriveConfig.from_values({"wheel_radius_scale": [1.01, 0.99, 1.0, 1.0]})
    assert config.geometry.wheel_radius_scale == (1.01, 0.99, 1.0, 1.0)
    c = DriveCore(config)
    c.on_twist([0.1, 0.0, 0.0], now_s=0.0)
    fl, fr, rl, rr = c.command(0.0).wheel_speeds_rad_s
    assert fl * 1.01 == pytest.approx(rl) and fr * 0.99 == pytest.approx(rr)
    for bad in ([1.0, 1.0, 1.0], [1.0, 1.0, 1.0, 1.2], [1.0, 1.0, 1.0, math.nan]):
        with pytest.raises(ParameterError, match="wheel_radius_scale"):
            DriveConfig.from_values({"wheel_radius_scale": bad})


def test_the_parameter_table_keeps_every_name_and_default() -> None:
    names = [s.name for s in DRIVE_PARAMS]
    assert names == [
        "wheel_radius", "lx", "ly", "wheel_radius_scale", "max_wheel_speed", "max_linear_speed",
        "max_angular_speed",
        "cmd_timeout", "command_rate", "use_stamped_cmd_vel", "publish_tf", "initial_x",
        "initial_y", "initial_yaw", "odom_frame_id", "base_frame_id", "frame_prefix",
        "wheel_joint_names",
        "odom_scale_x", "odom_scale_y", "odom_scale_yaw", "use_imu_heading", "imu_topic",
        "imu_heading", "imu_timeout", "odom_source", "config_file",
    ]  # fmt: skip
    defaults = {s.name: s.default for s in DRIVE_PARAMS}
    assert (defaults["wheel_radius"], defaults["lx"], defaults["ly"]) == (0.04, 0.10, 0.12)
    assert defaults["max_linear_speed"] == DEFAULT_ROBOT.limits.max_linear_speed_m_s
    assert (defaults["cmd_timeout"], defaults["command_rate"], defaults["imu_timeout"]) == (
        0.5,
        50.0,
        0.5,
    )
    assert defaults["imu_heading"] == "gyro_rate" and defaults["use_imu_heading"] is False


def test_for_geometry_keeps_the_other_defaults() -> None:
    config = DriveConfig.for_geometry(MecanumGeometry(0.05, 0.2, 0.3), cmd_timeout_s=2.0)
    assert config.geometry == MecanumGeometry(0.05, 0.2, 0.3)
    assert config.cmd_timeout_s == 2.0
    assert config.max_linear_speed_m_s == DriveConfig().max_linear_speed_m_s


def test_the_parameters_select_the_odometry() -> None:
    wheels = build_odometry(DriveConfig.from_values({"initial_x": 1.0}))
    assert isinstance(wheels, WheelOdometry) and wheels.imu_timeout_s is None
    assert wheels.pose == Pose2D(1.0, 0.0, 0.0)
    gyro = build_odometry(
        DriveConfig.from_values(
            {"use_imu_heading": True, "imu_heading": "orientation", "imu_timeout": 0.2}
        )
    )
    assert isinstance(gyro, GyroWheelOdometry) and isinstance(gyro.gyro, ImuYawTrack)
    assert gyro.imu_timeout_s == 0.2
    fused = build_odometry(DriveConfig.from_values({"odom_source": "fused", "initial_y": 2.0}))
    assert isinstance(fused, FusedOdometry) and isinstance(fused.gyro, GyroIntegrator)
    assert fused.filter.pose == Pose2D(0.0, 2.0, 0.0)


def test_the_odometry_noise_comes_from_the_robot_file(tmp_path: Path) -> None:
    from mecanum_description.robot import DEFAULT_ROBOT_CONFIG, RobotConfigError  # noqa: PLC0415

    text = DEFAULT_ROBOT_CONFIG.read_text(encoding="utf-8")
    packaged = "heading_coupling_std_rad_m: [0.0131, 0.0132]"
    assert packaged in text
    own = tmp_path / "robot.yaml"
    own.write_text(text.replace(packaged, "heading_coupling_std_rad_m: [0.002, 0.003]"), "utf-8")
    for source in ("wheels", "fused"):
        odometry = build_odometry(
            DriveConfig.from_values({"odom_source": source, "config_file": str(own)})
        )
        default = build_odometry(DriveConfig.from_values({"odom_source": source}))
        got = []
        for built in (odometry, default):
            if isinstance(built, FusedOdometry):
                got.append(built.filter.noise.wheels.heading_coupling_std_rad_m)
            else:
                assert isinstance(built, WheelOdometry)
                got.append(built.noise.heading_coupling_std_rad_m)
        assert got == [(0.002, 0.003), (0.0131, 0.0132)], source
    broken = tmp_path / "broken.yaml"
    broken.write_text(text.replace(packaged, "heading_coupling_std_rad_m: [0.01]"), "utf-8")
    with pytest.raises(RobotConfigError, match=r"broken\.yaml"):
        build_odometry(DriveConfig.from_values({"config_file": str(broken)}))


def test_a_twist_of_the_wrong_length_is_refused() -> None:
    c = core()
    assert c.on_twist([0.1, 0.0], now_s=0.0) is CommandVerdict.REJECTED_MALFORMED
    assert c.rejected_count == 1


@pytest.mark.parametrize(
    ("name", "value", "fragment"),
    [
        ("wheel_radius", 0.0, "below the minimum"),
        ("wheel_radius", "big", "expected a number"),
        ("cmd_timeout", math.nan, "finite"),
        ("command_rate", 5000.0, "above the maximum"),
        ("publish_tf", 1, "true or false"),
        ("wheel_joint_names", ["a", "b"], "expected 4 items"),
        ("no_such_parameter", 1.0, "unknown parameter"),
    ],
)
def test_bad_parameters_name_the_parameter_and_the_range(
    name: str, value: object, fragment: str
) -> None:
    with pytest.raises(ParameterError, match=fragment) as info:
        validate_all(DRIVE_PARAMS, {name: value})
    assert name in str(info.value)
