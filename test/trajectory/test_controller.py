"""Controller against the exact kinematic plant: convergence, latency compensation, limits."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mecanum_kinematics import MecanumGeometry, Pose2D
from mecanum_kinematics.odometry import arc_displacement
from mecanum_trajectory.closed_loop import KinematicPlant, run_closed_loop
from mecanum_trajectory.controller import (
    ControllerConfig,
    TrackingController,
    _limit_scale,
    _wheel_rows,
    body_twist_for_displacement,
)
from mecanum_trajectory.errors import ControllerError
from mecanum_trajectory.tracker import reference_limits
from mecanum_trajectory.trajectories import make_trajectory

GEOMETRY = MecanumGeometry(0.04, 0.10, 0.12)
CONFIG = ControllerConfig(geometry=GEOMETRY)
LIMITS = reference_limits(CONFIG)


@pytest.mark.parametrize("name", ["lemniscate", "circle", "square"])
@pytest.mark.parametrize("heading", ["fixed", "tangent"])
def test_kinematic_plant_tracks_exactly_with_compensated_latency(name, heading):
    trajectory = make_trajectory(name, heading=heading, limits=LIMITS, fit_to_limits=True)
    run = run_closed_loop(KinematicPlant(GEOMETRY), trajectory, CONFIG, latency_steps=1)
    assert run.errors.max_m < 1e-5
    assert run.errors.heading_max_rad < 1e-4


def test_converges_from_an_initial_offset():
    trajectory = make_trajectory("circle", limits=LIMITS, fit_to_limits=True)
    run = run_closed_loop(
        KinematicPlant(GEOMETRY), trajectory, CONFIG, start_pose=Pose2D(0.05, -0.04, 0.3)
    )
    e = run.errors.position_error_m
    assert e[0] == pytest.approx(np.hypot(0.05, 0.04))
    settled = run.t_s > 1.5
    assert np.max(e[settled]) < 1e-4
    assert np.max(np.abs(run.errors.heading_error_rad[settled])) < 1e-4
    # Limits hold on every command, even while correcting the offset.
    wheels = GEOMETRY.wheel_speeds_from_twist(run.commands)
    assert np.max(np.abs(wheels)) <= CONFIG.max_wheel_speed_rad_s + 1e-9
    assert (
        np.max(np.hypot(run.commands[:, 0], run.commands[:, 1]))
        <= CONFIG.max_linear_speed_m_s + 1e-12
    )


def test_uncompensated_latency_leaves_a_lag():
    trajectory = make_trajectory("circle", limits=LIMITS, fit_to_limits=True)
    blind = ControllerConfig(geometry=GEOMETRY, latency_s=0.0)
    lagging = run_closed_loop(KinematicPlant(GEOMETRY), trajectory, blind, latency_steps=2)
    compensated = run_closed_loop(
        KinematicPlant(GEOMETRY),
        trajectory,
        ControllerConfig(geometry=GEOMETRY, latency_s=0.04),
        latency_steps=2,
    )
    assert lagging.errors.mean_m > 100 * compensated.errors.mean_m
    assert compensated.errors.max_m < 1e-5


def test_integral_removes_a_steady_offset_from_a_biased_plant():
    class Slipping(KinematicPlant):
        def step(self, wheel_speeds_rad_s, seconds):
            super().step(np.asarray(wheel_speeds_rad_s) * 0.95, seconds)  # 5 % slip

    trajectory = make_trajectory("circle", limits=LIMITS, fit_to_limits=True, laps=2)
    plain = run_closed_loop(Slipping(GEOMETRY), trajectory, CONFIG)
    with_i = run_closed_loop(
        Slipping(GEOMETRY), trajectory, ControllerConfig(geometry=GEOMETRY, ki_1_s2=50.0)
    )
    late = plain.t_s > 10.0
    assert np.mean(with_i.errors.position_error_m[late]) < 0.5 * np.mean(
        plain.errors.position_error_m[late]
    )


def test_acceleration_limit_bounds_command_changes():
    config = ControllerConfig(geometry=GEOMETRY, max_linear_accel_m_s2=0.5)
    controller = TrackingController(make_trajectory("circle"), config)
    far = Pose2D(0.3, 0.3, 0.0)
    previous = np.zeros(3)
    for k in range(20):
        out = controller.command(k * config.period_s, far)
        assert np.hypot(*(out.twist - previous)[:2]) <= 0.5 * config.period_s + 1e-12
        assert out.limited
        previous = out.twist


def test_body_twist_for_displacement_inverts_the_arc():
    rng = np.random.default_rng(3)
    for _ in range(50):
        body = rng.normal(0, 0.1, 3)
        yaw = rng.uniform(-3, 3)
        world = arc_displacement(body, yaw)
        np.testing.assert_allclose(body_twist_for_displacement(world, yaw), body, atol=1e-12)


def test_bad_config_is_refused():
    with pytest.raises(ControllerError, match="kp_1_s"):
        ControllerConfig(kp_1_s=-1.0)
    with pytest.raises(ControllerError, match="above the control rate"):
        ControllerConfig(kp_1_s=80.0, control_rate_hz=50.0)


SPEED = st.floats(min_value=-20.0, max_value=20.0)


@given(twist=st.tuples(SPEED, SPEED, SPEED), limits=st.tuples(*[st.floats(0.01, 30.0)] * 3))
def test_the_scalar_speed_limit_scales_as_the_geometry_does(twist, limits):
    wheel, linear, angular = limits
    kwargs = {"max_wheel_speed": wheel, "max_linear_speed": linear, "max_angular_speed": angular}
    scale = _limit_scale(twist, _wheel_rows(GEOMETRY), **kwargs)
    assert scale == pytest.approx(float(GEOMETRY.limit_scale(np.array(twist), **kwargs)), rel=1e-12)


def test_law_stats_keep_a_bounded_window_of_solve_times_and_count_every_step():
    """An hour-long run must not grow the list the 2 Hz status takes percentiles over."""
    import numpy as np  # noqa: PLC0415

    from mecanum_kinematics.geometry import MecanumGeometry  # noqa: PLC0415
    from mecanum_trajectory.laws import SOLVE_TIME_WINDOW, LawStats  # noqa: PLC0415

    stats = LawStats(MecanumGeometry(0.04, 0.1, 0.12), 6.0, 50.0, 0.02)
    for k in range(SOLVE_TIME_WINDOW + 500):
        stats.note(np.zeros(3), 1.0 if k < 500 else 2.0)
    assert stats.steps == SOLVE_TIME_WINDOW + 500
    assert len(stats.solve_times_s) == SOLVE_TIME_WINDOW
    assert stats.percentile_s(0.0) == 2.0  # the oldest 500 have left the window
