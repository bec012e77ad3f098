"""WheelOdometry: exact arc integration of wheel position increments, robust to bad samples."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanum_kinematics import MecanumGeometry, OdometryUpdate, Pose2D, WheelOdometry

G = MecanumGeometry(wheel_radius=0.04, lx=0.10, ly=0.12)


def drive(
    odom: WheelOdometry, twist: tuple[float, float, float], seconds: float, rate_hz: float
) -> None:
    """Feed the encoder positions of a constant twist, as a robot's wheels would produce them."""
    wheels = G.wheel_speeds_from_twist(twist)
    n = round(seconds * rate_hz)
    q0 = np.zeros(4) if odom._last_positions is None else odom._last_positions.copy()
    t0 = 0.0 if odom._last_stamp_s is None else odom._last_stamp_s
    if odom._last_positions is None:
        assert odom.update(q0, t0) is OdometryUpdate.INITIALIZED
    for k in range(1, n + 1):
        assert odom.update(q0 + wheels * k / rate_hz, t0 + k / rate_hz) is OdometryUpdate.UPDATED


@pytest.mark.parametrize("rate_hz", [2.0, 10.0, 100.0])
def test_circle_closes_exactly_at_any_rate(rate_hz: float) -> None:
    # vx = 0.2 m/s, wz = 0.4 rad/s: a circle of radius 0.5 m, one lap in 2 pi / 0.4 s.
    odom = WheelOdometry(G)
    period = 2 * math.pi / 0.4
    drive(odom, (0.2, 0.0, 0.4), period, rate_hz * (round(period * rate_hz) / (period * rate_hz)))
    x, y, yaw = odom.pose
    assert math.hypot(x, y) < 1e-9
    assert abs(yaw) < 1e-9
    assert odom.distance_m == pytest.approx(0.2 * period, rel=1e-9)


def test_half_circle_ends_at_the_diameter() -> None:
    odom = WheelOdometry(G)
    drive(odom, (0.2, 0.0, 0.4), math.pi / 0.4, 7.0 / (math.pi / 0.4) * 10)  # 70 samples
    x, y, yaw = odom.pose
    assert x == pytest.approx(0.0, abs=1e-9)
    assert y == pytest.approx(1.0, abs=1e-9)
    assert abs(yaw) == pytest.approx(math.pi, abs=1e-9)


def test_strafe_and_twist() -> None:
    odom = WheelOdometry(G)
    drive(odom, (0.0, 0.1, 0.0), 2.0, 50.0)
    assert odom.pose == pytest.approx(Pose2D(0.0, 0.2, 0.0), abs=1e-12)
    np.testing.assert_allclose(odom.twist, [0.0, 0.1, 0.0], atol=1e-12)


def test_covariance_grows_with_distance() -> None:
    odom = WheelOdometry(G)
    drive(odom, (0.2, 0.0, 0.0), 1.0, 50.0)
    c1 = odom.pose_covariance
    drive(odom, (0.2, 0.0, 0.0), 1.0, 50.0)
    c2 = odom.pose_covariance
    assert np.all(np.diag(c1) > 0)
    assert np.all(np.diag(c2) > np.diag(c1))
    np.testing.assert_allclose(c2, c2.T)
    assert np.all(np.linalg.eigvalsh(c2) >= -1e-15)


def test_first_sample_is_only_a_baseline() -> None:
    odom = WheelOdometry(G)
    assert odom.update([100.0, -5.0, 3.0, 7.0], 12.0) is OdometryUpdate.INITIALIZED
    assert odom.pose == Pose2D(0.0, 0.0, 0.0)


def test_encoder_jump_is_skipped_and_integration_goes_on() -> None:
    odom = WheelOdometry(G, max_wheel_speed=6.4)
    drive(odom, (0.1, 0.0, 0.0), 1.0, 50.0)
    before = odom.pose
    q = odom._last_positions.copy()
    assert (
        odom.update(q + np.array([0.0, 500.0, 0.0, 0.0]), 1.02)
        is OdometryUpdate.SKIPPED_POSITION_JUMP
    )
    assert odom.pose == before
    # The jumped reading is the new baseline: normal motion from there integrates again.
    w = G.wheel_speeds_from_twist((0.1, 0.0, 0.0))
    q_new = q + np.array([0.0, 500.0, 0.0, 0.0]) + w * 0.02
    assert odom.update(q_new, 1.04) is OdometryUpdate.UPDATED
    assert odom.pose.x == pytest.approx(before.x + 0.002, abs=1e-12)


def test_time_going_backwards_is_skipped() -> None:
    odom = WheelOdometry(G)
    drive(odom, (0.1, 0.0, 0.0), 1.0, 50.0)
    before = odom.pose
    q = odom._last_positions
    assert odom.update(q + 0.1, 0.5) is OdometryUpdate.SKIPPED_TIME_NOT_INCREASING
    assert odom.update(q + 0.1, 0.5) is OdometryUpdate.SKIPPED_TIME_NOT_INCREASING
    assert odom.pose == before


def test_non_finite_sample_is_ignored() -> None:
    odom = WheelOdometry(G)
    drive(odom, (0.1, 0.0, 0.0), 0.2, 50.0)
    before = odom.pose
    assert odom.update([math.nan, 0, 0, 0], 5.0) is OdometryUpdate.SKIPPED_NON_FINITE
    assert odom.pose == before


def test_reset_to_a_pose() -> None:
    odom = WheelOdometry(G)
    drive(odom, (0.1, 0.0, 0.2), 1.0, 50.0)
    odom.reset(Pose2D(1.0, 2.0, 7.0))
    x, y, yaw = odom.pose
    assert (x, y) == (1.0, 2.0)
    assert yaw == pytest.approx(7.0 - 2 * math.pi)
    assert np.all(odom.pose_covariance == 0)
    assert odom.update([1.0, 1.0, 1.0, 1.0], 0.0) is OdometryUpdate.INITIALIZED
