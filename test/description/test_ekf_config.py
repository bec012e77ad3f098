"""The shipped robot_localization ekf.yaml matches what the drive and the IMU publish."""

from __future__ import annotations

import numpy as np
import yaml

from mecanum_description.interfaces import IMU, ODOM
from mecanum_description.robot import PACKAGE_DIR
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.wheel_odometry import WheelOdometry

AXES = ["x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz", "vroll", "vpitch", "vyaw"]
AXES += ["ax", "ay", "az"]


def _fused(config: list[bool]) -> set[str]:
    assert len(config) == 15
    return {axis for axis, on in zip(AXES, config, strict=True) if on}


def test_ekf_fuses_the_wheel_twist_and_the_gyro_rate_in_2d() -> None:
    params = yaml.safe_load((PACKAGE_DIR / "config" / "ekf.yaml").read_text())
    p = params["ekf_filter_node"]["ros__parameters"]
    assert p["two_d_mode"] is True
    assert p["odom0"] == ODOM.name and p["imu0"] == IMU.name
    assert _fused(p["odom0_config"]) == {"vx", "vy", "vyaw"}
    assert _fused(p["imu0_config"]) == {"vyaw"}
    assert p["world_frame"] == p["odom_frame"] == "odom"


def test_the_wheel_twist_covariance_robot_localization_weighs_is_never_singular() -> None:
    g = MecanumGeometry(0.04, 0.10, 0.12)
    odom = WheelOdometry(g)
    q = np.zeros(4)
    for k, twist in enumerate([(0.0, 0.0, 0.0)] * 3 + [(0.2, -0.1, 0.5)] * 3):
        q = q + g.wheel_speeds_from_twist(twist) * 0.02
        assert odom.update(q, 0.02 * k).name in ("INITIALIZED", "UPDATED")
        assert np.all(np.linalg.eigvalsh(odom.twist_covariance) > 0.0)
    moving = odom.twist_covariance
    # Slip grows with speed: the moving robot's twist is less certain than the standing one's.
    standing = WheelOdometry(g)
    for k in range(3):
        standing.update(np.zeros(4), 0.02 * k)
    assert np.all(np.diag(moving) > np.diag(standing.twist_covariance))
