"""World <-> body velocity rotations (thesis eqs 1-5) and angle wrapping."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from mecanum_kinematics import body_from_world, world_from_body, wrap_angle
from mecanum_kinematics.frames import wrap_angle_of

angles = st.floats(-20.0, 20.0)
values = st.floats(-5.0, 5.0)


def test_quarter_turn() -> None:
    np.testing.assert_allclose(
        world_from_body([1.0, 0.0, 0.3], math.pi / 2), [0.0, 1.0, 0.3], atol=1e-15
    )
    np.testing.assert_allclose(
        world_from_body([0.0, 1.0, 0.0], math.pi / 2), [-1.0, 0.0, 0.0], atol=1e-15
    )


@given(vx=values, vy=values, wz=values, yaw=angles)
def test_body_from_world_inverts_world_from_body(
    vx: float, vy: float, wz: float, yaw: float
) -> None:
    v = np.array([vx, vy, wz])
    np.testing.assert_allclose(body_from_world(world_from_body(v, yaw), yaw), v, atol=1e-12)


def test_vectorised_over_headings() -> None:
    yaw = np.linspace(-3, 3, 7)
    v = np.tile([1.0, 0.0, 0.0], (7, 1))
    out = world_from_body(v, yaw)
    np.testing.assert_allclose(out[:, 0], np.cos(yaw))
    np.testing.assert_allclose(out[:, 1], np.sin(yaw))


@given(angle=st.floats(-1e3, 1e3))
def test_wrap_angle_range_and_equivalence(angle: float) -> None:
    w = float(wrap_angle(angle))
    assert -math.pi <= w < math.pi
    assert math.isclose(math.cos(w), math.cos(angle), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(angle), abs_tol=1e-9)


@given(angle=st.floats(-1e3, 1e3) | st.sampled_from([math.pi, -math.pi, 3 * math.pi, 0.0, -0.0]))
def test_wrap_angle_of_one_float_is_wrap_angle_exactly(angle: float) -> None:
    assert wrap_angle_of(angle) == float(wrap_angle(angle))
