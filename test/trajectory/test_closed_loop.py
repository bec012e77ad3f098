"""Closed loop with the MuJoCo simulator (no ROS): the thesis's circle, both feedback sources."""

from __future__ import annotations

import pytest

from mecanum_kinematics.drive import DriveConfig
from mecanum_sim import MecanumSim
from mecanum_trajectory.closed_loop import Feedback, run_closed_loop
from mecanum_trajectory.controller import ControllerConfig
from mecanum_trajectory.tracker import reference_limits
from mecanum_trajectory.trajectories import make_trajectory


@pytest.fixture(scope="module")
def sim():
    return MecanumSim.from_config()


def test_mujoco_circle_true_pose_within_a_tenth_of_the_thesis(sim):
    config = ControllerConfig(geometry=sim.geometry)
    trajectory = make_trajectory("circle", limits=reference_limits(config), fit_to_limits=True)
    run = run_closed_loop(sim, trajectory, config, drive=DriveConfig.for_geometry(sim.geometry))
    # Thesis Table IV: mean 5.75 mm, max 16.7 mm; the target is a tenth of both.
    assert run.errors.mean_m < 0.575e-3
    assert run.errors.max_m < 1.667e-3
    assert run.limited_fraction < 0.01


def test_mujoco_lemniscate_wheel_odometry_stays_on_the_figure(sim):
    config = ControllerConfig(geometry=sim.geometry)
    trajectory = make_trajectory(
        "lemniscate", heading="tangent", limits=reference_limits(config), fit_to_limits=True
    )
    run = run_closed_loop(sim, trajectory, config, feedback=Feedback.WHEEL_ODOMETRY)
    # Fed wheel odometry, the controller follows the odometry closely; the true error is the
    # odometry's drift (roller slip), a few cm at most over one lap.
    assert run.errors.max_m < 0.05
    fed_error = ((run.feedback[:, :2] - run.reference[:, :2]) ** 2).sum(axis=1) ** 0.5
    assert fed_error.max() < 2e-3
