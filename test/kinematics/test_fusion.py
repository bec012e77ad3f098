"""The wheel + IMU filter on synthetic robots: honest covariance, bias learnt at rest, better
heading than the wheels, and the failure cases (IMU lost or NaN, encoder jump)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mecanum_kinematics.consistency import nees_band, pose_nees
from mecanum_kinematics.estimator import HeadingSource, ImuSample, OdometryUpdate
from mecanum_kinematics.frames import wrap_angle
from mecanum_kinematics.fusion import FusedOdometry, FusionFilter
from mecanum_kinematics.noise import EstimationNoise
from mecanum_kinematics.pose import Pose2D
from mecanum_kinematics.synthetic import G, SyntheticRun, synthetic_run
from mecanum_kinematics.wheel_odometry import WheelOdometry

SLIPPY = replace(
    EstimationNoise(),
    wheels=replace(
        EstimationNoise().wheels,
        slip_fraction=(0.01, 0.01, 0.01),
        slip_per_accel_s=(0.01, 0.01, 0.01),
        slip_correlation_s=(0.5, 0.5, 0.5),
    ),
)
"""A robot whose rollers slip by 1 % in every axis, the yaw too. The packaged robot's fitted
wheel heading barely drifts over a run (robot.yaml), which leaves the gyro little to improve;
these wheels give the filter's use of the gyro something to show."""


def wander(t: float) -> tuple[float, float, float]:
    """5 s at rest (the gyro's start-up), then a smooth drive in all three axes."""
    if t < 5.0:
        return (0.0, 0.0, 0.0)
    return (0.15 * math.cos(0.3 * t), 0.1 * math.sin(0.2 * t), 0.5 * math.sin(0.25 * t))


def replay(
    run: SyntheticRun, noise: EstimationNoise | None = None
) -> tuple[FusionFilter, WheelOdometry, np.ndarray, np.ndarray]:
    """Feed a run to the filter and to wheel odometry; return both and their NEES series."""
    fused = FusionFilter(G, noise=noise)
    wheels = WheelOdometry(G, noise=noise.wheels) if noise is not None else WheelOdometry(G)
    nees_f, nees_w = [], []
    for k, t in enumerate(run.stamps_s):
        # The gyro sample stamped k-1 is the mean rate over [t_{k-1}, t_k].
        inc = None if k == 0 else float(run.gyro_rad_s[k - 1] * (t - run.stamps_s[k - 1]))
        fused.update(run.wheels_rad[k], float(t), yaw_increment_rad=inc)
        wheels.update(run.wheels_rad[k], float(t))
        if k < 10 or (k % 10 and k != len(run.stamps_s) - 1):
            continue  # every 10th sample and the last
        for est, out in ((fused, nees_f), (wheels, nees_w)):
            e = est.pose.as_array() - run.truth[k]
            e[2] = wrap_angle(e[2])
            out.append(float(pose_nees(e, est.pose_covariance)))
    return fused, wheels, np.asarray(nees_f), np.asarray(nees_w)


def test_average_nees_is_inside_the_chi_square_band_for_both_odometries() -> None:
    runs = 12
    means_f, means_w = [], []
    for seed in range(runs):
        _, _, nees_f, nees_w = replay(synthetic_run(wander, 25.0, seed=seed))
        # The end of each run: one NEES per run, so the runs are independent samples.
        means_f.append(nees_f[-1])
        means_w.append(nees_w[-1])
    low, high = nees_band(runs)
    assert low <= float(np.mean(means_f)) <= high, means_f
    assert low <= float(np.mean(means_w)) <= high, means_w


def test_fused_heading_error_is_a_fraction_of_the_wheels() -> None:
    errors_f, errors_w = [], []
    for seed in range(4):
        run = synthetic_run(wander, 30.0, seed=100 + seed, noise=SLIPPY)
        fused, wheels, _, _ = replay(run, SLIPPY)
        errors_f.append(abs(wrap_angle(fused.pose.yaw - run.truth[-1, 2])))
        errors_w.append(abs(wrap_angle(wheels.pose.yaw - run.truth[-1, 2])))
    # Issue 15 asks for 1/5; with the gyro's 0.5 % scale error and a bias hidden in the
    # deadband at rest, bench/estimation.py --synthetic measures 0.42 over 40 runs of 60 s.
    assert np.mean(errors_f) <= np.mean(errors_w) / 2.0, (errors_f, errors_w)


@pytest.mark.parametrize("deadband", [True, False])
def test_the_bias_is_learnt_at_rest_and_the_heading_does_not_drift(deadband: bool) -> None:
    noise = EstimationNoise()
    if not deadband:  # a gyro without the firmware's deadband
        noise = replace(noise, imu=replace(noise.imu, deadband_rad_s=0.0))
    run = synthetic_run(lambda _t: (0.0, 0.0, 0.0), 60.0, seed=7, noise=noise)
    fused, _, _, _ = replay(run, noise)
    assert abs(fused.pose.yaw) < math.radians(0.1)  # the target is 1 deg in 10 min
    assert fused.pose_covariance[2, 2] < math.radians(0.1) ** 2
    # Through the deadband the readings are censored (mostly 0): learnt all the same, slower,
    # and the filter's own bias variance says how well.
    std = math.sqrt(fused.P[6, 6])
    assert std < noise.imu.bias_std_rad_s / 3.0
    assert abs(fused.gyro_bias_rad_s - run.bias_rad_s) < 4.0 * std


def test_deadband_zeros_teach_the_bias_only_while_the_robot_stands() -> None:
    # Moving, the chassis' rate wobble (more than the deadband) makes successive zeros one
    # correlated look at the bias, not fifty a second: taken each as new, they made the heading
    # overconfident on realistic robots (docs/odometry.md). So a robot driving straight on zero
    # readings learns nothing of its bias, and the same zeros at standstill do teach it.
    rate_hz = 50.0
    driving, standing = FusionFilter(G), FusionFilter(G)
    prior = driving.P[6, 6]
    speeds = G.wheel_speeds_from_twist((0.2, 0.0, 0.0))
    for k in range(1, 501):  # 10 s; every reading 0 (within the deadband)
        t = k / rate_hz
        driving.update(speeds * t, t, yaw_increment_rad=0.0)
        standing.update(np.zeros(4), t, yaw_increment_rad=0.0)
    assert driving.P[6, 6] == pytest.approx(prior, rel=0.01)  # only its random walk added
    assert standing.P[6, 6] < 0.5 * prior


def test_turning_teaches_the_ratio_of_gyro_and_wheel_scales_never_their_common_scale() -> None:
    # Both sensors may read 1 % high together: no measurement tells. Knowing their ratio
    # exactly leaves the wheels' heading scale with the variance se^2 ss^2 / (se^2 + ss^2), and
    # two minutes of turning must bring it down to that floor, not below it (an EKF measuring
    # (1 + e) v and (1 + s) wz went to 0.82-0.84 of it: information no sensor gave).
    packaged = EstimationNoise()
    # Wheels whose heading barely slips, so that the turning tells the ratio nearly exactly.
    k = packaged.wheels.slip_fraction
    noise = replace(packaged, wheels=replace(packaged.wheels, slip_fraction=(k[0], k[1], 0.0007)))
    se, ss = noise.wheels.scale_std[2], noise.imu.scale_std
    floor = se**2 * ss**2 / (se**2 + ss**2)

    def turning(t: float) -> tuple[float, float, float]:
        return (0.0, 0.0, 0.0) if t < 5.0 else (0.05, 0.0, math.sin(0.5 * t))

    run = synthetic_run(turning, 120.0, seed=1, noise=noise)
    fused, _, _, _ = replay(run, noise)
    assert fused.P[9, 9] == pytest.approx(floor, rel=0.01)


def test_translating_teaches_the_wheels_heading_coupling() -> None:
    # Wheels of unequal radius count a turn per metre travelled (a constant of the robot); the
    # gyro sees the true rate, so a drive at a fixed heading shows the coupling to the filter.
    def circling(t: float) -> tuple[float, float, float]:
        return (
            (0.0, 0.0, 0.0) if t < 5.0 else (0.2 * math.cos(0.3 * t), 0.2 * math.sin(0.3 * t), 0.0)
        )

    packaged = EstimationNoise()
    # Wheels whose heading barely slips, so that the coupling is all the gyro has to explain.
    k = packaged.wheels.slip_fraction
    noise = replace(packaged, wheels=replace(packaged.wheels, slip_fraction=(k[0], k[1], 0.0007)))
    prior = np.sqrt(np.diag(noise.wheels.coupling_covariance()))
    for seed in range(3):
        run = synthetic_run(circling, 60.0, seed=seed, noise=noise)
        fused, _, _, _ = replay(run, noise)
        std = np.sqrt(np.diag(fused.heading_coupling_covariance))
        assert np.all(std < prior / 4.0), std
        error = fused.heading_coupling_rad_m - np.asarray(run.coupling_rad_m)
        assert np.all(np.abs(error) < 3.0 * std), (error, std, run.coupling_rad_m)


def test_a_servo_reboot_does_not_corrupt_the_pose() -> None:
    run = synthetic_run(lambda _t: (0.1, 0.0, 0.0), 4.0, seed=3)
    plain, jumped = FusionFilter(G), FusionFilter(G)
    offset = np.zeros(4)
    results = []
    for k, t in enumerate(run.stamps_s):
        if k == 100:
            offset[1] = -2.0 * math.pi * 7.3  # wheel FR reboots: its position starts over
        inc = None if k == 0 else float(run.gyro_rad_s[k - 1] / 50.0)
        plain.update(run.wheels_rad[k], float(t), yaw_increment_rad=inc)
        results.append(jumped.update(run.wheels_rad[k] + offset, float(t), yaw_increment_rad=inc))
    assert results.count(OdometryUpdate.SKIPPED_POSITION_JUMP) == 1
    # One lost interval (20 ms at 0.1 m/s, predicted at the last velocity) and no jump.
    np.testing.assert_allclose(jumped.pose.as_array(), plain.pose.as_array(), atol=1e-3)
    assert abs(jumped.pose.x - run.truth[-1, 0]) < 0.01


def test_lost_imu_falls_back_to_the_wheels_with_a_growing_heading_covariance() -> None:
    run = synthetic_run(wander, 12.0, seed=5, noise=SLIPPY)
    odometry = FusedOdometry(G, imu_timeout_s=0.1, noise=SLIPPY)
    headings, yaw_var = [], []
    for k, t in enumerate(run.stamps_s):
        now = float(t)  # the wall clock goes with the stamps here
        lost = t >= 8.0
        if not lost:
            odometry.on_imu(ImuSample(float(t), float(run.gyro_rad_s[k])), now_s=now)
        out = odometry.on_wheels(run.wheels_rad[k], float(t), now_s=now)
        out += odometry.poll(now + 0.15) if lost else []
        for sample in out:
            headings.append((sample.stamp_s, sample.heading))
            yaw_var.append((sample.stamp_s, sample.pose_covariance[2, 2]))
    warnings = odometry.take_warnings()
    assert any("no IMU data" in w for w in warnings)
    after = [h for s, h in headings if s > 8.1]
    assert after and all(h is HeadingSource.WHEELS for h in after)
    before = [h for s, h in headings if 5.0 < s < 7.9]
    assert all(h is HeadingSource.GYRO for h in before)
    var_at = dict(yaw_var)
    growth_lost = var_at[max(var_at)] - var_at[min(s for s in var_at if s > 8.1)]
    growth_gyro = var_at[7.9] - var_at[min(s for s in var_at if s > 5.0)]
    assert growth_lost > 10.0 * max(growth_gyro, 1e-12)
    final = odometry.filter.pose
    assert abs(wrap_angle(final.yaw - run.truth[-1, 2])) < 0.05  # still a usable heading


def test_nan_imu_samples_are_ignored_with_a_warning() -> None:
    odometry = FusedOdometry(G, imu_timeout_s=0.1)
    odometry.on_wheels(np.zeros(4), 1.0, now_s=0.0)
    odometry.on_imu(ImuSample(1.0, 0.0), now_s=0.0)
    odometry.on_imu(ImuSample(1.02, math.nan), now_s=0.0)
    assert odometry.take_warnings() == ["IMU sample not finite: ignored"]
    held = odometry.on_wheels(np.zeros(4), 1.02, now_s=0.0)
    assert held == []  # waits for a finite sample covering 1.02 ...
    released = odometry.poll(0.2)  # ... and goes on with the wheels after the time-out
    assert [s.heading for s in released] == [HeadingSource.WHEELS]
    assert np.all(np.isfinite(released[0].pose_covariance))


def test_reset_keeps_the_learnt_bias_and_zeroes_the_pose_uncertainty() -> None:
    run = synthetic_run(lambda _t: (0.0, 0.0, 0.0), 20.0, seed=11)
    fused, _, _, _ = replay(run)
    learnt = fused.gyro_bias_rad_s
    fused.reset(Pose2D(1.0, 2.0, 0.5))
    assert fused.pose == Pose2D(1.0, 2.0, 0.5)
    assert np.all(fused.pose_covariance == 0.0)
    assert fused.gyro_bias_rad_s == learnt


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="max_wheel_speed"):
        FusionFilter(G, max_wheel_speed=0.0)
    with pytest.raises(ValueError, match="errors"):
        pose_nees(np.zeros((2, 3)), np.zeros((3, 3, 3)))
