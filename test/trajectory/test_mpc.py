"""The MPC tracker's QP: exact tracking of a followable reference, active limits where a reference
asks too much, the constrained optimum (checked against an independent solver), determinism, and
the fallback to the feedback law."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import LinearConstraint, minimize

from mecanum_kinematics import MecanumGeometry
from mecanum_kinematics.odometry import Pose2D
from mecanum_trajectory.closed_loop import KinematicPlant, run_closed_loop
from mecanum_trajectory.controller import ControllerConfig
from mecanum_trajectory.errors import ControllerError
from mecanum_trajectory.laws import ControllerKind, make_law
from mecanum_trajectory.mpc import (
    MpcConfig,
    MpcController,
    PeriodResponse,
    QpModel,
    reference_window,
)
from mecanum_trajectory.tracker import reference_limits
from mecanum_trajectory.trajectories import Circle, Transformed, make_trajectory

GEOMETRY = MecanumGeometry(0.04, 0.10, 0.12)
CONFIG = MpcConfig(geometry=GEOMETRY)
FEEDBACK = ControllerConfig(geometry=GEOMETRY, latency_s=0.0)
LIMITS = reference_limits(FEEDBACK)


def closed_loop(trajectory, config=CONFIG, latency_steps=0):
    law = make_law(ControllerKind.MPC, trajectory, FEEDBACK, config)
    run = run_closed_loop(KinematicPlant(GEOMETRY), trajectory, FEEDBACK, law=law,
                          latency_steps=latency_steps)  # fmt: skip
    return run, law.stats


@pytest.mark.parametrize(("name", "heading"), [("circle", "fixed"), ("square", "tangent")])
def test_a_followable_reference_is_followed_exactly(name, heading):
    trajectory = make_trajectory(name, heading=heading, limits=LIMITS, fit_to_limits=True)
    run, stats = closed_loop(trajectory)
    assert run.errors.max_m < 2e-5  # OSQP's tolerance, not a tracking lag
    assert run.errors.heading_max_rad < 1e-4
    assert stats.fallbacks == 0
    assert stats.wheel_speed_excess == 0 and stats.wheel_accel_excess == 0


def test_latency_is_predicted_through_the_commands_in_flight():
    trajectory = make_trajectory("circle", limits=LIMITS, fit_to_limits=True)
    config = MpcConfig(geometry=GEOMETRY, latency_s=0.04)  # two periods at 50 Hz
    run, _ = closed_loop(trajectory, config, latency_steps=2)
    blind, _ = closed_loop(trajectory, MpcConfig(geometry=GEOMETRY), latency_steps=2)
    assert run.errors.max_m < 1e-4
    assert blind.errors.mean_m > 10 * run.errors.mean_m


def test_too_fast_a_reference_drives_the_wheels_at_their_limit_and_no_further():
    # Twice the speed the wheels can give: the constrained optimum runs them at the limit.
    trajectory = Circle(0.5, peak_speed_m_s=0.5)
    controller = MpcController(trajectory, CONFIG)
    wheel_peaks, changes = [], []
    pose = trajectory.start_pose()
    plant = KinematicPlant(GEOMETRY)
    plant.reset(pose)
    last = np.zeros(4)
    for k in range(150):
        step = controller.solve(k * CONFIG.period_s, plant.pose)
        assert step.solved
        controller.record(step.twist)
        wheels = GEOMETRY.wheel_speeds_from_twist(step.twist)
        wheel_peaks.append(np.max(np.abs(wheels)))
        changes.append(np.max(np.abs(wheels - last)) / CONFIG.period_s)
        last = wheels
        plant.step(wheels, CONFIG.period_s)
    wheel_peaks, changes = np.array(wheel_peaks), np.array(changes)
    limit = CONFIG.max_wheel_speed_rad_s
    # The start from rest is the wheel-acceleration limit at work ...
    assert changes[0] == pytest.approx(CONFIG.max_wheel_accel_rad_s2, rel=1e-3)
    assert np.all(changes <= CONFIG.max_wheel_accel_rad_s2 * (1 + 1e-6))
    # ... then the wheel-speed limit is active and never exceeded.
    assert np.all(wheel_peaks <= limit * (1 + 1e-6))
    assert np.mean(wheel_peaks[50:] > 0.99 * limit) > 0.9


def test_a_pose_far_off_the_reference_gives_the_constrained_optimum():
    horizon = 6
    config = MpcConfig(geometry=GEOMETRY, horizon_steps=horizon, disturbance_gain=0.0)
    trajectory = make_trajectory("circle", limits=LIMITS, fit_to_limits=True)
    controller = MpcController(trajectory, config)
    pose = Pose2D(0.5, -0.3, 0.4)  # half a metre off: no plan within the limits reaches it
    step = controller.solve(3.0, pose)
    assert step.solved
    # The same QP, solved by SLSQP from scipy, independently of OSQP.
    model = QpModel(config)
    start = np.array([pose.x, pose.y, pose.yaw, 0.0, 0.0, 0.0])
    reference, twist = reference_window(trajectory, 3.0, config, pose.yaw)
    hessian, gradient, _, _ = model.cost(start, reference, twist, np.zeros(3))
    lower, upper = model.bounds(np.zeros(3))
    scale = 1.0 / np.max(np.abs(np.diag(hessian)))  # a cost of order one for the check
    best = minimize(
        lambda c: scale * (0.5 * c @ hessian @ c + gradient @ c),
        np.zeros(3 * horizon),
        jac=lambda c: scale * (hessian @ c + gradient),
        hess=lambda c: scale * hessian,
        constraints=[LinearConstraint(model.constraints.toarray(), lower, upper)],
        method="trust-constr",
        options={"maxiter": 5000, "gtol": 1e-12, "xtol": 1e-12},
    )
    assert best.constr_violation < 1e-9
    osqp_plan = step.plan
    objective = 0.5 * osqp_plan @ hessian @ osqp_plan + gradient @ osqp_plan
    assert scale * objective == pytest.approx(best.fun, rel=1e-3)
    assert np.allclose(step.twist, best.x[:3], atol=2e-3)
    wheels = GEOMETRY.wheel_speeds_from_twist(step.twist)
    assert np.max(np.abs(wheels)) <= CONFIG.max_wheel_accel_rad_s2 * CONFIG.period_s * (1 + 1e-6)


def test_the_same_inputs_give_the_same_commands():
    trajectory = make_trajectory("circle", heading="tangent", limits=LIMITS, fit_to_limits=True)
    first, _ = closed_loop(trajectory)
    again, _ = closed_loop(trajectory)
    assert np.array_equal(first.commands, again.commands)


def test_a_failed_solve_falls_back_to_the_feedback_law_and_is_counted():
    trajectory = Transformed.starting_at(make_trajectory("circle"), Pose2D(0, 0, 0))
    config = MpcConfig(geometry=GEOMETRY, max_iterations=1)  # never converges
    law = make_law(ControllerKind.MPC, trajectory, FEEDBACK, config)
    feedback = make_law(ControllerKind.FEEDBACK, trajectory, FEEDBACK)
    out = law.command(1.0, Pose2D(0.01, 0.0, 0.0))
    expected = feedback.command(1.0, Pose2D(0.01, 0.0, 0.0))
    assert law.stats.fallbacks == 1
    assert "maximum iterations" in law.stats.last_fallback
    assert np.allclose(out.twist, expected.twist)


def test_bad_config_is_refused():
    with pytest.raises(ControllerError, match="horizon_steps"):
        MpcConfig(geometry=GEOMETRY, horizon_steps=0)
    with pytest.raises(ControllerError, match="max_wheel_accel_rad_s2"):
        MpcConfig(geometry=GEOMETRY, max_wheel_accel_rad_s2=-1.0)


def test_the_mpc_weights_are_tracker_parameters():
    """Tuning the MPC needs no code: its weights are trajectory_tracker parameters."""
    from mecanum_description.errors import MecanumError  # noqa: PLC0415
    from mecanum_trajectory.tracker import TrackerParams  # noqa: PLC0415

    defaults = TrackerParams.from_values({}).mpc_config()
    assert defaults == MpcConfig(geometry=defaults.geometry, control_rate_hz=50.0,
                                 latency_s=defaults.latency_s, time_limit_s=0.015)  # fmt: skip
    tuned = TrackerParams.from_values({
        "controller": "mpc", "mpc_position_weight": 2e5, "mpc_yaw_weight": 3e4,
        "mpc_input_weight": 0.5, "mpc_rate_weight": 0.25, "mpc_terminal_factor": 4.0,
        "mpc_disturbance_gain": 0.0,
    }).mpc_config()  # fmt: skip
    assert (tuned.position_weight_1_m2, tuned.yaw_weight_1_rad2, tuned.input_weight) == (
        2e5,
        3e4,
        0.5,
    )
    assert (tuned.rate_weight, tuned.terminal_factor, tuned.disturbance_gain) == (0.25, 4.0, 0.0)
    with pytest.raises(MecanumError, match="mpc_rate_weight"):
        TrackerParams.from_values({"mpc_rate_weight": -1.0})
    model = TrackerParams.from_values({"servo_time_constant": 0.011, "servo_dead_time": 0.006})
    assert (model.mpc_config().servo_time_constant_s, model.mpc_config().dead_time_s) == (
        0.011,
        0.006,
    )


def test_the_rate_weight_weighs_the_correction_not_the_reference():
    """The QP's cost is r |J d_j|^2 + s |J (d_j - d_{j-1})|^2 on the correction d = c - c_ref."""
    horizon = 5
    config = MpcConfig(geometry=GEOMETRY, horizon_steps=horizon, input_weight=0.7, rate_weight=2.0)
    trajectory = make_trajectory("circle", limits=LIMITS, fit_to_limits=True)
    model = QpModel(config)
    pose = trajectory.sample(2.0).pose
    start = np.array([*pose, 0.0, 0.0, 0.0])
    reference, twist = reference_window(trajectory, 2.0, config, float(pose[2]))
    last, last_reference = np.array([0.05, -0.02, 0.1]), np.array([0.04, 0.01, 0.2])
    hessian, gradient, gamma, offset = model.cost(
        start, reference, twist, last, last_reference_twist=last_reference
    )
    jac = GEOMETRY.jacobian
    weights = np.tile([config.position_weight_1_m2] * 2 + [config.yaw_weight_1_rad2], horizon)

    def explicit(c):
        poses = gamma @ c + offset - reference[1:].reshape(-1)
        d = (c.reshape(horizon, 3) - twist).tolist()
        changes = np.diff(np.vstack([last - last_reference, d]), axis=0)
        return (
            poses @ (weights * poses)
            + config.input_weight * np.sum((np.asarray(d) @ jac.T) ** 2)
            + config.rate_weight * np.sum((changes @ jac.T) ** 2)
        )

    rng = np.random.default_rng(3)
    plans = [rng.normal(scale=0.1, size=3 * horizon) for _ in range(4)]
    quadratic = [0.5 * c @ hessian @ c + gradient @ c for c in plans]
    # The same function up to a constant: equal differences between any two plans.
    assert np.allclose(
        np.diff(quadratic), np.diff([explicit(c) for c in plans]), rtol=1e-9, atol=1e-9
    )


def test_a_heavy_rate_weight_still_follows_a_followable_reference():
    # Weighing the correction's rate leaves the reference's own accelerations free.
    trajectory = make_trajectory("square", heading="tangent", limits=LIMITS, fit_to_limits=True)
    heavy = MpcConfig(geometry=GEOMETRY, rate_weight=1e4 * CONFIG.rate_weight)
    run, stats = closed_loop(trajectory, heavy)
    assert run.errors.max_m < 2e-5
    assert stats.wheel_speed_excess == 0 and stats.wheel_accel_excess == 0


def test_the_speed_limit_reaches_v_max_along_the_body_axes():
    config = MpcConfig(geometry=GEOMETRY, horizon_steps=5)
    model = QpModel(config)
    _, upper = model.bounds(np.zeros(3))
    polygon = model.constraints.toarray()[-16 * 5 :]
    for direction in ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0)):
        plan = np.tile(config.max_linear_speed_m_s * np.array(direction), 5)
        rows = polygon @ plan
        assert np.all(rows <= upper[-16 * 5 :] * (1 + 1e-12))
        assert np.max(rows / upper[-16 * 5 :]) == pytest.approx(1.0)


def _delayed_lag(velocity, commands, *, tau_s, dead_s, period_s=0.02, substeps=20000):
    """A fine simulation of the twist behind a dead time and a first-order lag (per axis).

    ``commands[0]`` acts before the first period; ``commands[1:]`` are sent one per period.
    Returns each period's mean twist and the twist at its end.
    """
    h = period_s / substeps
    v = np.array(velocity, dtype=np.float64)
    means, ends = [], []
    for prev, command in itertools.pairwise(commands):
        total = np.zeros_like(v)
        for k in range(substeps):
            acting = prev if (k + 0.5) * h < dead_s else command
            # Exact over the substep (midpoint integral of the exponential).
            target = np.asarray(acting)
            fall = np.exp(-h / tau_s)
            total += (target + (v - target) * tau_s * (1.0 - fall) / h) * h
            v = target + (v - target) * fall
        means.append(total / period_s)
        ends.append(v.copy())
    return np.array(means), np.array(ends)


@pytest.mark.parametrize(("tau_s", "dead_s"), [(0.011, 0.006), (0.02, 0.0), (0.004, 0.015)])
def test_the_period_response_is_exact_for_a_dead_time_and_a_lag(tau_s, dead_s):
    response = PeriodResponse.of(0.02, tau_s, dead_s)
    commands = [np.array([0.1, -0.05, 0.3]), np.array([0.2, 0.0, -0.1]), np.array([0.15, 0.1, 0.0])]
    means, ends = _delayed_lag([0.05, -0.02, 0.1], commands, tau_s=tau_s, dead_s=dead_s)
    v = np.array([0.05, -0.02, 0.1])
    for j in range(2):
        v, mean = response.step(v, commands[j], commands[j + 1])
        assert np.allclose(mean, means[j], atol=1e-7)
        assert np.allclose(v, ends[j], atol=1e-7)


def test_without_a_lag_the_dead_time_splits_the_period_between_the_commands():
    response = PeriodResponse.of(0.02, 0.0, 0.005)
    end, mean = response.step(np.zeros(3), np.full(3, 1.0), np.full(3, 2.0))
    assert np.allclose(mean, 0.25 * 1.0 + 0.75 * 2.0)
    assert np.allclose(end, 2.0)


def test_whole_periods_of_dead_time_count_as_latency():
    config = MpcConfig(geometry=GEOMETRY, latency_s=0.02, dead_time_s=0.046)
    assert config.latency_steps == 3
    assert config.dead_fraction_s == pytest.approx(0.006)
    assert MpcConfig(geometry=GEOMETRY, dead_time_s=0.04).latency_steps == 2


def test_the_qp_predicts_a_plan_through_the_dead_time_and_the_lag():
    # Straight moves at yaw 0: the kinematics are linear and the prediction must be exact.
    config = MpcConfig(
        geometry=GEOMETRY, horizon_steps=8, servo_time_constant_s=0.011, dead_time_s=0.006
    )
    model = QpModel(config)
    n = config.horizon_steps
    rng = np.random.default_rng(3)
    plan = np.column_stack([rng.uniform(-0.1, 0.1, (n, 2)), np.zeros(n)])
    last, v0 = np.array([0.05, 0.02, 0.0]), np.array([0.04, 0.01, 0.0])
    reference = np.zeros((n + 1, 3))
    start = np.concatenate([[0.3, -0.2, 0.0], v0])
    _, _, gamma, offset = model.cost(start, reference, np.zeros((n, 3)), last)
    predicted = (gamma @ plan.reshape(-1) + offset).reshape(n, 3)
    means, _ = _delayed_lag(v0, [last, *plan], tau_s=0.011, dead_s=0.006, substeps=2000)
    expected = start[:3] + config.period_s * np.cumsum(means, axis=0)
    assert np.allclose(predicted, expected, atol=1e-8)
    # The model without the dead time mispredicts the same plan by far more.
    blind = QpModel(MpcConfig(geometry=GEOMETRY, horizon_steps=8, servo_time_constant_s=0.011))
    _, _, gamma_b, offset_b = blind.cost(start, reference, np.zeros((n, 3)), last)
    off = np.abs((gamma_b @ plan.reshape(-1) + offset_b).reshape(n, 3) - expected).max()
    assert off > 1e-5
