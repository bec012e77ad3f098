"""Identification: the fits on synthetic data with known answers, and on a hidden twin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanum_bringup.identify import (
    SIDE,
    TURN,
    IdentifyError,
    IdentifyInputs,
    Series,
    _lag_response,
    fit_geometry,
    fit_gyro,
    fit_odometry_scale,
    fit_response,
    identify,
)

RADII = np.array([0.0398, 0.0402, 0.0401, 0.0399])
L_TRUE = 0.2213


def _increments(rng: np.random.Generator, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    body = rng.normal(0.0, [0.05, 0.05, 0.2], (n, 3))
    wheels = np.column_stack(
        [
            (body[:, 0] + SIDE[i] * body[:, 1] + TURN[i] * L_TRUE * body[:, 2]) / RADII[i]
            for i in range(4)
        ]
    )
    return body, wheels + rng.normal(0.0, 1e-4, wheels.shape)


def test_geometry_fit_recovers_per_wheel_radius_and_l() -> None:
    body, wheels = _increments(np.random.default_rng(1))
    radii, length = fit_geometry(body, wheels)
    for estimate, true in zip(radii, RADII, strict=True):
        assert estimate.value == pytest.approx(true, rel=2e-4)
        assert 0.0 < estimate.std < 1e-5
        assert abs(estimate.value - true) < 5.0 * estimate.std
    assert length.value == pytest.approx(L_TRUE, rel=5e-4)


def test_odometry_scale_is_true_over_odometry_motion() -> None:
    body, wheels = _increments(np.random.default_rng(2))
    radius = float(np.mean(RADII)) * 1.02  # the believed radius is 2 % too large
    scale = fit_odometry_scale(body, wheels, radius, L_TRUE)
    assert scale["x"].value == pytest.approx(1.0 / 1.02, rel=2e-3)
    assert scale["y"].value == pytest.approx(1.0 / 1.02, rel=2e-3)


def test_gyro_fit_uses_turning_plateaus() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 40.0, 0.01)
    # Plateaus of +-0.5 and +-1.0 rad/s with rests between.
    rate = np.select(
        [(t > 2) & (t < 8), (t > 10) & (t < 16), (t > 18) & (t < 24), (t > 26) & (t < 32)],
        [0.5, -0.5, 1.0, -1.0],
        0.0,
    )
    bias, scale = 0.0012, 0.997
    reported = scale * rate + bias + rng.normal(0.0, 0.0014, t.size)
    reported[np.abs(reported) < 0.0032] = 0.0  # the firmware's dead band
    b, s = fit_gyro(Series(t, reported[:, None]), Series(t, rate[:, None]))
    assert b.value == pytest.approx(bias, abs=1e-4)
    assert s.value == pytest.approx(scale, abs=2e-4)
    with pytest.raises(IdentifyError, match="turning left"):
        fit_gyro(Series(t, reported[:, None]), Series(t, np.abs(rate)[:, None]))


def test_response_fit_recovers_time_constant_and_dead_time() -> None:
    t = np.arange(0.0, 12.0, 0.01)
    u = np.where((t % 2.0) < 1.0, 3.0, -1.0)[:, None] * np.ones((1, 4))
    command = Series(t, u)
    y = _lag_response(command, t, 0.025, 0.0075, 0.0005)
    y = np.round(y / 0.024) * 0.024  # velocity register quantisation
    tau, dead = fit_response(command, Series(t, y))
    assert tau.value == pytest.approx(0.025, rel=0.05)
    assert dead.value == pytest.approx(0.0075, abs=5e-4)
    with pytest.raises(IdentifyError, match="never change"):
        fit_response(Series(t, np.ones((t.size, 4))), Series(t, y))


def _still_inputs(axis_motion: np.ndarray) -> IdentifyInputs:
    t = np.arange(0.0, 20.0, 0.01)
    pose = np.column_stack([axis_motion[0] * t, axis_motion[1] * t, axis_motion[2] * t])
    wheels = np.column_stack(
        [(pose[:, 0] + SIDE[i] * pose[:, 1] + TURN[i] * 0.22 * pose[:, 2]) / 0.04 for i in range(4)]
    )
    return IdentifyInputs(
        joint_positions=Series(t, wheels),
        joint_velocities=Series(t, np.gradient(wheels, t, axis=0)),
        commands=None,
        reference_pose=Series(t, pose),
        reference_twist=None,
        gyro_z=None,
        nominal_radius_m=0.04,
        nominal_lx_plus_ly_m=0.22,
    )


def test_a_bag_without_sideways_motion_is_refused_naming_the_axis() -> None:
    with pytest.raises(IdentifyError, match=r"no motion on the sideways \(y\) axis"):
        identify(_still_inputs(np.array([0.1, 0.0, 0.0])))


def test_to_json_has_the_documented_keys() -> None:
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 60.0, 0.01)
    twist = np.column_stack([0.1 * np.sin(0.3 * t), 0.1 * np.cos(0.2 * t), 0.5 * np.sin(0.15 * t)])
    yaw = np.cumsum(twist[:, 2]) * 0.01
    c, s = np.cos(yaw), np.sin(yaw)
    xy = (
        np.cumsum(
            np.column_stack([c * twist[:, 0] - s * twist[:, 1], s * twist[:, 0] + c * twist[:, 1]]),
            axis=0,
        )
        * 0.01
    )
    rates = np.column_stack(
        [
            (twist[:, 0] + SIDE[i] * twist[:, 1] + TURN[i] * 0.22 * twist[:, 2]) / 0.04
            for i in range(4)
        ]
    )
    angles = np.cumsum(rates, axis=0) * 0.01
    inputs = IdentifyInputs(
        joint_positions=Series(t, angles),
        joint_velocities=Series(t, rates),
        commands=None,
        reference_pose=Series(t, np.column_stack([xy, yaw])),
        reference_twist=Series(t, twist),
        gyro_z=Series(t, (twist[:, 2] + rng.normal(0, 1e-3, t.size))[:, None]),
        nominal_radius_m=0.04,
        nominal_lx_plus_ly_m=0.22,
    )
    doc = identify(inputs).to_json()
    for key in (
        "wheel_radius_m",
        "lx_plus_ly_m",
        "odometry_scale",
        "gyro_bias_rad_s",
        "gyro_scale",
        "servo_time_constant_s",
        "latency_s",
    ):
        assert key in doc
        assert f"{key}_std" in doc
    assert len(doc["wheel_radius_m"]) == 4
    assert set(doc["odometry_scale"]) == {"x", "y", "yaw"}
    assert doc["servo_time_constant_s"] is None  # no commands in these inputs
    assert doc["lx_plus_ly_m"] == pytest.approx(0.22, rel=1e-3)
    # Euler-integrated synthetic poses: within 0.2 %.
    assert all(math.isclose(r, 0.04, rel_tol=2e-3) for r in doc["wheel_radius_m"])
