"""SimStepper, the node's pure logic: commands by name, lockstep release, sim-time time-out."""

from __future__ import annotations

import numpy as np
import pytest

from mecanum_kinematics.errors import ParameterError
from mecanum_kinematics.odometry import Pose2D
from mecanum_kinematics.params import validate_all
from mecanum_sim import MecanumSim, SimError
from mecanum_sim.stepper import (
    SIM_PARAMS,
    SimNodeConfig,
    SimStepper,
    build_stepper,
    check_period,
)

NAMES = ("wheel_fl_joint", "wheel_fr_joint", "wheel_rl_joint", "wheel_rr_joint")


@pytest.fixture(scope="module")
def sim() -> MecanumSim:
    return MecanumSim.from_config()


@pytest.fixture
def stepper(sim: MecanumSim) -> SimStepper:
    s = SimStepper(sim, period_s=0.01, cmd_timeout_s=0.05, joint_names=NAMES)
    s.reset(Pose2D(0.0, 0.0, 0.0))
    return s


def test_commands_are_matched_by_name_in_any_order(stepper: SimStepper) -> None:
    names = ["wheel_rr_joint", "extra_joint", "wheel_fl_joint", "wheel_rl_joint", "wheel_fr_joint"]
    assert stepper.on_command(names, [4.0, 9.0, 1.0, 3.0, 2.0], 0.0)
    np.testing.assert_array_equal(stepper.command_in_force(), [1.0, 2.0, 3.0, 4.0])


def test_malformed_commands_are_ignored(stepper: SimStepper) -> None:
    assert not stepper.on_command(NAMES[:3], [1.0, 1.0, 1.0], 0.0)
    assert not stepper.on_command(NAMES, [1.0, float("nan"), 1.0, 1.0], 0.0)
    assert not stepper.on_command(NAMES, [1.0, 1.0], 0.0)
    np.testing.assert_array_equal(stepper.command_in_force(), np.zeros(4))


def test_only_a_command_stamped_like_the_current_state_releases_a_step(
    stepper: SimStepper,
) -> None:
    stepper.advance()
    stepper.advance()
    assert stepper.time_s == pytest.approx(0.02)
    assert not stepper.on_command(NAMES, [1.0] * 4, 0.01)  # stale: answers the previous state
    assert not stepper.on_command(NAMES, [1.0] * 4, 0.03)
    assert stepper.on_command(NAMES, [1.0] * 4, 0.0201)  # within half a period
    # Stale commands still update the command in force (a late answer is better than none).
    np.testing.assert_array_equal(stepper.command_in_force(), np.ones(4))


def test_no_command_for_cmd_timeout_of_sim_time_zeroes_the_wheels(stepper: SimStepper) -> None:
    stepper.on_command(NAMES, [3.0] * 4, 0.0)
    for _ in range(5):
        stepper.advance()
        assert stepper.command_in_force()[0] == 3.0
    stepper.advance()  # 0.06 s since the command > 0.05 s
    np.testing.assert_array_equal(stepper.command_in_force(), np.zeros(4))


def test_state_and_reset(stepper: SimStepper) -> None:
    stepper.on_command(NAMES, [4.0] * 4, 0.0)
    for _ in range(5):
        stepper.advance()
    state = stepper.state()
    assert state.time_s == pytest.approx(0.05)
    assert state.wheel_velocities.shape == (4,) and state.wheel_positions[0] > 0.0
    stepper.reset(Pose2D(1.0, 2.0, 0.5))
    state = stepper.state()
    assert state.time_s == 0.0
    assert state.pose == pytest.approx((1.0, 2.0, 0.5), abs=1e-6)
    np.testing.assert_array_equal(stepper.command_in_force(), np.zeros(4))


def test_period_must_be_whole_physics_steps(sim: MecanumSim) -> None:
    assert check_period(sim, 0.01) is None
    assert "not a whole number" in (check_period(sim, 0.003) or "")
    values = validate_all(SIM_PARAMS, {"publish_rate": 300.0})
    with pytest.raises(SimError, match="publish_rate"):
        build_stepper(SimNodeConfig.from_values(values))


def test_parameter_table_defaults_and_ranges() -> None:
    config = SimNodeConfig.from_values({})
    assert config.period_s == pytest.approx(0.01)
    assert config.real_time_factor == 1.0 and not config.lockstep
    assert config.timestep_s is None and config.joint_names == NAMES
    with pytest.raises(ParameterError, match="real_time_factor"):
        validate_all(SIM_PARAMS, {"real_time_factor": 0.0})
