"""Heading fusion (mecanum_kinematics.heading): the gyro and orientation tracks, and pairing wheel
samples with their IMU data; also the wheel odometry's calibration."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mecanum_kinematics import MecanumGeometry, OdometryUpdate, Pose2D, WheelOdometry
from mecanum_kinematics.noise import ImuNoise
from mecanum_kinematics.odometry import (
    GyroIntegrator,
    GyroWheelOdometry,
    HeadingSource,
    ImuSample,
    ImuYawTrack,
    OdometryCalibration,
)

G = MecanumGeometry(wheel_radius=0.04, lx=0.10, ly=0.12)
RATE_HZ = 50.0


def wheel_positions(twist: tuple[float, float, float], t_s: float) -> np.ndarray:
    """Encoder angles after driving a constant twist from zero for ``t_s``."""
    return G.wheel_speeds_from_twist(twist) * t_s


def test_calibration_scales_each_axis_of_the_increment() -> None:
    calibration = OdometryCalibration(scale_x=1.02, scale_y=0.9, scale_yaw=0.5)
    odom = WheelOdometry(G, calibration=calibration)
    for k in range(51):
        odom.update(wheel_positions((0.1, 0.1, 0.0), k / RATE_HZ), k / RATE_HZ)
    assert odom.pose == pytest.approx(Pose2D(0.102, 0.09, 0.0), abs=1e-12)
    np.testing.assert_allclose(odom.twist, [0.102, 0.09, 0.0], atol=1e-12)
    odom.reset()
    for k in range(51):
        odom.update(wheel_positions((0.0, 0.0, 1.0), k / RATE_HZ), k / RATE_HZ)
    assert odom.pose.yaw == pytest.approx(0.5, abs=1e-12)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_calibration_refuses_non_positive_or_non_finite_factors(bad: float) -> None:
    with pytest.raises(ValueError, match="scale_y must be a finite number > 0"):
        OdometryCalibration(scale_y=bad)


def test_gyro_increment_replaces_the_wheels_heading() -> None:
    # The wheels say "straight on" (slip hides the turn); the gyro says 0.4 rad/s: the pose is
    # the arc of (0.2, 0, 0.4), the same as odometry of wheels that did see the turn.
    with_gyro = WheelOdometry(G, calibration=OdometryCalibration(scale_yaw=1.3))
    reference = WheelOdometry(G)
    for k in range(101):
        t = k / RATE_HZ
        increment = None if k == 0 else 0.4 / RATE_HZ
        with_gyro.update(wheel_positions((0.2, 0.0, 0.0), t), t, yaw_increment_rad=increment)
        reference.update(wheel_positions((0.2, 0.0, 0.4), t), t)
    assert with_gyro.pose == pytest.approx(reference.pose, abs=1e-12)
    assert with_gyro.twist[2] == pytest.approx(0.4, abs=1e-12)
    # A non-finite increment falls back to the wheels (scaled by scale_yaw).
    t = 101 / RATE_HZ
    q = wheel_positions((0.0, 0.0, 1.0), 1.0 / RATE_HZ) + wheel_positions((0.2, 0.0, 0.0), t)
    yaw = with_gyro.pose.yaw
    assert with_gyro.update(q, t, yaw_increment_rad=math.nan) is OdometryUpdate.UPDATED
    assert with_gyro.pose.yaw - yaw == pytest.approx(1.3 / RATE_HZ, abs=1e-12)


def test_gyro_heading_has_the_smaller_heading_variance_when_turning() -> None:
    wheels_only = WheelOdometry(G)
    with_gyro = WheelOdometry(G)
    for k in range(251):
        t = k / RATE_HZ
        q = wheel_positions((0.2, 0.0, 1.0), t)
        wheels_only.update(q, t)
        with_gyro.update(q, t, yaw_increment_rad=None if k == 0 else 1.0 / RATE_HZ)
    yaw_var_wheels = wheels_only.pose_covariance[2, 2]
    yaw_var_gyro = with_gyro.pose_covariance[2, 2]
    # The wheels: the yaw scale error times the 5 rad turned, plus 250 samples of slip at
    # the yaw's slip fraction of the surface speed (0.2 + L * 1.0 m/s), correlated over its
    # correlation time, plus the heading coupling over the 1 m driven forward. The gyro: its bias
    # over the 5 s (it grows with the square of the time), its scale error times the 5 rad
    # turned, its white noise and the rate wobble each of its 250 samples aliases (and a bias
    # walk too small to count here).
    n = wheels_only.noise
    lever = G.lx + G.ly
    k_yaw, tau_yaw = n.slip_fraction[2], n.slip_correlation_s[2]
    slip_rate_var = 2.0 * (k_yaw * (0.2 + lever)) ** 2 * tau_yaw * RATE_HZ
    slip_var = 250 * slip_rate_var / lever**2 / RATE_HZ**2
    coupling_var = (n.heading_coupling_std_rad_m[0] * 1.0) ** 2
    expected_wheels = (n.scale_std[2] * 5.0) ** 2 + slip_var + coupling_var
    assert yaw_var_wheels == pytest.approx(expected_wheels, rel=2e-3)
    imu = with_gyro.imu_noise
    expected_gyro = (
        (imu.bias_std_rad_s * 5.0) ** 2
        + (imu.scale_std * 5.0) ** 2
        + imu.noise_density_rad_s_sqrt_hz**2 * 5.0
        + 250 * (imu.rate_alias_std_rad_s / RATE_HZ) ** 2
    )
    assert yaw_var_gyro == pytest.approx(expected_gyro, rel=1e-3)
    assert with_gyro.twist_covariance[2, 2] < wheels_only.twist_covariance[2, 2]
    assert with_gyro.pose_covariance[0, 0] < wheels_only.pose_covariance[0, 0]


def test_gyro_integrator_is_the_trapezoid_of_the_samples() -> None:
    gyro = GyroIntegrator()
    for k in range(11):  # a ramp 0 -> 1 rad/s over 1 s: exactly integrated by trapezoids
        assert gyro.add(0.1 * k, 0.1 * k)
    assert gyro.increment(0.0, 1.0) == pytest.approx(0.5, abs=1e-12)
    assert gyro.increment(0.2, 0.4) == pytest.approx(0.06, abs=1e-12)
    # Ends between samples are interpolated.
    assert gyro.increment(0.25, 0.35) == pytest.approx(0.03, abs=1e-12)
    assert gyro.increment(0.5, 1.1) is None  # not covered yet
    assert gyro.increment(-0.1, 0.5) is None  # before the first sample
    gyro.discard_before(0.45)
    assert gyro.increment(0.45, 1.0) == pytest.approx(0.5 - 0.45**2 / 2, abs=1e-12)
    assert gyro.increment(0.3, 0.45) is None  # discarded
    assert not gyro.add(1.1, math.nan)
    # A stamp that goes back (a simulation reset) starts the buffer over.
    assert gyro.add(0.0, 2.0)
    assert gyro.latest_stamp_s == 0.0
    assert gyro.increment(0.0, 1.0) is None


def feed(
    fused: GyroWheelOdometry, *, gyro_first: bool, steps: int
) -> list[tuple[float, HeadingSource]]:
    """Wheels of a constant twist and a gyro showing 0.5 rad/s, in either order per stamp."""
    out = []
    for k in range(steps):
        t = 10.0 + k / RATE_HZ
        q = wheel_positions((0.1, 0.05, 0.45), k / RATE_HZ)  # wheels see a bit less turn
        if gyro_first:
            out += fused.on_gyro(t, 0.5)
            out += fused.on_wheels(q, t, now_s=0.0)
        else:
            samples = fused.on_wheels(q, t, now_s=0.0)
            assert samples == [] or k == 0  # waits for the gyro (not for the first sample)
            out += samples
            out += fused.on_gyro(t, 0.5)
    return [(s.stamp_s, s.heading) for s in out]


@pytest.mark.parametrize("gyro_first", [True, False])
def test_each_wheel_sample_gets_its_gyro_whatever_the_arrival_order(gyro_first: bool) -> None:
    fused = GyroWheelOdometry(WheelOdometry(G), gyro_timeout_s=0.5)
    out = feed(fused, gyro_first=gyro_first, steps=51)
    assert [s for s, _ in out] == pytest.approx([10.0 + k / RATE_HZ for k in range(51)])
    assert [h for _, h in out[1:]] == [HeadingSource.GYRO] * 50
    # One second at 0.5 rad/s from the gyro, whatever the wheels say.
    assert fused.odometry.pose.yaw == pytest.approx(0.5, abs=1e-12)
    assert fused.pending_count == 0 and fused.wheel_heading_count == 0


def test_arrival_order_does_not_change_the_result() -> None:
    a = GyroWheelOdometry(WheelOdometry(G), gyro_timeout_s=0.5)
    b = GyroWheelOdometry(WheelOdometry(G), gyro_timeout_s=0.5)
    feed(a, gyro_first=True, steps=40)
    feed(b, gyro_first=False, steps=40)
    assert a.odometry.pose == b.odometry.pose
    np.testing.assert_array_equal(a.odometry.pose_covariance, b.odometry.pose_covariance)


def test_lost_gyro_times_out_to_the_wheels_heading_and_comes_back() -> None:
    fused = GyroWheelOdometry(WheelOdometry(G), gyro_timeout_s=0.2)
    feed(fused, gyro_first=True, steps=10)
    t = 10.0 + 10 / RATE_HZ
    q = wheel_positions((0.1, 0.05, 0.45), 10 / RATE_HZ)
    assert fused.on_wheels(q, t, now_s=100.0) == []  # waits for the gyro
    assert fused.poll(100.1) == []  # still within the time-out
    released = fused.poll(100.2)
    assert [(s.stamp_s, s.heading) for s in released] == [(t, HeadingSource.WHEELS)]
    assert fused.gyro_lost
    # While the gyro is lost, wheel samples go through at once: /odom never stalls.
    t2 = t + 1 / RATE_HZ
    q2 = wheel_positions((0.1, 0.05, 0.45), 11 / RATE_HZ)
    now = fused.on_wheels(q2, t2, now_s=100.3)
    assert [(s.stamp_s, s.heading, s.result) for s in now] == [
        (t2, HeadingSource.WHEELS, OdometryUpdate.UPDATED)
    ]
    assert fused.wheel_heading_count == 2
    # The gyro is back: the next sample waits for it again and takes its heading.
    t3 = t2 + 1 / RATE_HZ
    assert fused.on_gyro(t2, 0.5) == []
    assert not fused.gyro_lost
    assert fused.on_wheels(wheel_positions((0.1, 0.05, 0.45), 12 / RATE_HZ), t3, now_s=101) == []
    back = fused.on_gyro(t3, 0.5)
    assert [(s.stamp_s, s.heading) for s in back] == [(t3, HeadingSource.GYRO)]
    assert back[0].pose == fused.odometry.pose


def test_too_many_waiting_samples_release_the_oldest_with_the_wheels_heading() -> None:
    fused = GyroWheelOdometry(WheelOdometry(G), gyro_timeout_s=10.0, max_pending=3)
    fused.on_gyro(10.0, 0.0)
    out = []
    for k in range(6):
        out += fused.on_wheels(
            wheel_positions((0.1, 0.0, 0.0), k / RATE_HZ), 10 + k / RATE_HZ, now_s=0
        )
    assert [s.heading for s in out] == [HeadingSource.WHEELS] * 3
    assert fused.pending_count == 3


def test_refuses_a_bad_time_out() -> None:
    with pytest.raises(ValueError, match="gyro_timeout_s must be > 0"):
        GyroWheelOdometry(WheelOdometry(G), gyro_timeout_s=0.0)


def test_orientation_track_gives_yaw_changes_across_the_wrap() -> None:
    track = ImuYawTrack()
    for k in range(11):  # from 3.0 rad up through pi to 3.0 + 1.0 rad (wrapped)
        yaw = math.remainder(3.0 + 0.1 * k, 2 * math.pi)
        assert track.add(0.02 * k, yaw)
    assert track.increment(0.0, 0.2) == pytest.approx(1.0, abs=1e-12)
    assert track.increment(0.01, 0.03) == pytest.approx(0.1, abs=1e-12)  # interpolated ends
    assert track.increment(0.1, 0.3) is None
    assert not track.add(0.3, math.nan)


def test_odometry_can_follow_the_imu_orientation_instead_of_the_rate() -> None:
    fused = GyroWheelOdometry(WheelOdometry(G), gyro_timeout_s=0.5, track=ImuYawTrack())
    out = []
    for k in range(51):
        t = 10.0 + k / RATE_HZ
        out += fused.on_wheels(wheel_positions((0.1, 0.0, 0.0), k / RATE_HZ), t, now_s=0.0)
        # A turn whose rate changes between samples: the orientation knows the exact angle.
        out += fused.on_orientation(t, 0.3 * (k / RATE_HZ) ** 2)
    assert [s.heading for s in out[1:]] == [HeadingSource.GYRO] * 50
    assert fused.odometry.pose.yaw == pytest.approx(0.3, abs=1e-12)
    with pytest.raises(TypeError, match="on_gyro needs a GyroIntegrator"):
        fused.on_gyro(12.0, 0.0)


def test_the_estimator_interface_takes_the_part_of_the_imu_sample_its_track_needs() -> None:
    rate = GyroWheelOdometry(WheelOdometry(G), gyro_timeout_s=0.5)
    yaw = GyroWheelOdometry(WheelOdometry(G), gyro_timeout_s=0.5, track=ImuYawTrack())
    for k in range(26):
        t = 10.0 + k / RATE_HZ
        q = wheel_positions((0.1, 0.0, 0.0), k / RATE_HZ)
        # The orientation says 0.2 rad/s, the rate says 0.4 rad/s: each odometry takes its own.
        sample = ImuSample(t, 0.4, 0.2 * (k / RATE_HZ))
        for odometry in (rate, yaw):
            odometry.on_wheels(q, t, now_s=0.0)
            odometry.on_imu(sample, now_s=0.0)
    assert rate.odometry.pose.yaw == pytest.approx(0.2, abs=1e-12)
    assert yaw.odometry.pose.yaw == pytest.approx(0.1, abs=1e-12)
    assert rate.take_warnings() == [] and yaw.take_warnings() == []


def test_warnings_say_when_the_imu_is_lost_or_gives_no_orientation() -> None:
    fused = GyroWheelOdometry(WheelOdometry(G), gyro_timeout_s=0.2, track=ImuYawTrack())
    fused.on_imu(ImuSample(10.0, 0.0, None), now_s=0.0)
    assert any("no orientation" in w for w in fused.take_warnings())
    fused.on_wheels(wheel_positions((0.1, 0.0, 0.0), 0.0), 10.0, now_s=0.0)
    fused.on_wheels(wheel_positions((0.1, 0.0, 0.0), 0.02), 10.02, now_s=0.0)
    assert len(fused.poll(1.0)) == 1
    warnings = fused.take_warnings()
    assert len(warnings) == 1 and "no IMU data for 0.2 s" in warnings[0]
    assert fused.take_warnings() == []  # said once
    fused.on_imu(ImuSample(10.04, math.nan, math.nan), now_s=1.0)
    assert fused.take_warnings() == ["IMU sample not finite: ignored"]


def test_gyro_readings_inside_the_deadband_still_carry_the_bias() -> None:
    # The firmware reports |rate| <= 3 LSB as 0, but the chassis' rate wobble dithers the
    # deadband and most of the bias gets through (docs/odometry.md): a robot holding its heading
    # on zeros drifts by g b t all the same (g the dither's gain), and its heading variance says
    # so; turning, the bias passes in full.
    imu = ImuNoise()
    gain = imu.deadband_bias_gain
    assert 0.75 < gain < 0.95  # the packaged wobble: 0.82 without the sensor's noise (docs)
    no_wobble = replace(imu, rate_alias_std_rad_s=0.0, noise_density_rad_s_sqrt_hz=1e-7)
    # Without dither only a bias beyond the deadband itself (a 3-sigma one) gets through.
    assert no_wobble.deadband_bias_gain < 0.15
    assert replace(imu, deadband_rad_s=0.0).deadband_bias_gain == 1.0

    def heading_variance(turn_rad_s: float) -> float:
        odometry = WheelOdometry(G)
        for k in range(501):
            t = k / RATE_HZ
            odometry.update(
                wheel_positions((0.2, 0.0, 0.0), t), t, yaw_increment_rad=turn_rad_s / RATE_HZ
            )
        return float(odometry.pose_covariance[2, 2])

    white = (
        imu.noise_density_rad_s_sqrt_hz**2 * 10.0 + 500 * (imu.rate_alias_std_rad_s / RATE_HZ) ** 2
    )
    held = heading_variance(0.0)
    assert held == pytest.approx((gain * imu.bias_std_rad_s * 10.0) ** 2 + white, rel=1e-3)
    turning = heading_variance(0.5)  # 0.5 rad/s: the bias in full, and the scale error
    scale_share = (imu.scale_std * 0.5 * 10.0) ** 2
    assert turning == pytest.approx(
        (imu.bias_std_rad_s * 10.0) ** 2 + white + scale_share, rel=0.05
    )
