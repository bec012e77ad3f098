"""Run options -> node parameters (pure), and the progress line."""

from __future__ import annotations

import io
import math
from pathlib import Path

import pytest

from mecanum_bringup.errors import RunOptionsError
from mecanum_bringup.progress import ProgressBar
from mecanum_bringup.run_plan import OdomSource, SimRunOptions, default_out_dir, sim_node_parameters
from mecanum_kinematics import MecanumGeometry, ParameterError
from mecanum_kinematics.params import ParamSpec

SIM_SPECS = (
    ParamSpec("publish_rate", 100.0, "", 1.0, 1000.0),
    ParamSpec("lockstep", False, ""),
    ParamSpec("real_time_factor", 1.0, "", 0.01, 1000.0),
    ParamSpec("config_file", "", ""),
    ParamSpec("initial_x", 0.0, "", -1e3, 1e3),
    ParamSpec("initial_y", 0.0, "", -1e3, 1e3),
    ParamSpec("initial_yaw", 0.0, "", -10.0, 10.0),
)
G = MecanumGeometry(0.05, 0.11, 0.13)
REALISM_SPECS = (
    ParamSpec("realism", "ideal", "", choices=("ideal", "realistic")),
    ParamSpec("seed", -1, "", -1, 2**31 - 1),
)


def test_drive_and_tracker_get_the_urdf_geometry_and_the_odometry_topic() -> None:
    params = sim_node_parameters(
        SimRunOptions(odom=OdomSource.WHEEL), G, max_wheel_speed_rad_s=6.0, sim_specs=SIM_SPECS
    )
    for node in ("mecanum_drive", "trajectory_tracker"):
        assert (params[node]["wheel_radius"], params[node]["lx"], params[node]["ly"]) == (
            0.05,
            0.11,
            0.13,
        )
        assert params[node]["max_wheel_speed"] == 6.0
    assert params["trajectory_tracker"]["odom_topic"] == "odom"
    assert params["trajectory_tracker"]["command_on_odometry"] is True
    assert params["mecanum_drive"]["command_rate"] == 0.0
    assert params["mecanum_sim"]["lockstep"] is True


def test_the_drive_believes_the_identified_per_wheel_radii(tmp_path: Path) -> None:
    from mecanum_bringup.run_plan import plan_sim_run  # noqa: PLC0415
    from mecanum_description.robot import DEFAULT_ROBOT_CONFIG  # noqa: PLC0415

    config = tmp_path / "robot.yaml"
    text = DEFAULT_ROBOT_CONFIG.read_text(encoding="utf-8")
    config.write_text(
        text.replace("odometry:\n", "odometry:\n  wheel_radius_scale: [1.01, 0.99, 1.0, 1.0]\n"),
        encoding="utf-8",
    )
    params = plan_sim_run(SimRunOptions(config_path=config), sim_specs=SIM_SPECS)
    assert params["mecanum_drive"]["wheel_radius_scale"] == [1.01, 0.99, 1.0, 1.0]
    assert "wheel_radius_scale" not in params["trajectory_tracker"]
    plain = plan_sim_run(SimRunOptions(), sim_specs=SIM_SPECS)
    assert plain["mecanum_drive"]["wheel_radius_scale"] == [1.0, 1.0, 1.0, 1.0]


def test_fused_feedback_runs_the_drive_filter_on_odom() -> None:
    for odom, source in ((OdomSource.FUSED, "fused"), (OdomSource.WHEEL, "wheels")):
        params = sim_node_parameters(
            SimRunOptions(odom=odom), G, max_wheel_speed_rad_s=6.0, sim_specs=SIM_SPECS
        )
        assert params["mecanum_drive"]["odom_source"] == source
        assert params["trajectory_tracker"]["odom_topic"] == "odom"


def test_paced_mode_uses_timers() -> None:
    options = SimRunOptions(lockstep=False, real_time_factor=2.0)
    params = sim_node_parameters(options, G, max_wheel_speed_rad_s=6.0, sim_specs=SIM_SPECS)
    assert params["trajectory_tracker"]["command_on_odometry"] is False
    assert params["trajectory_tracker"]["odom_topic"] == "ground_truth/odom"
    assert params["mecanum_drive"]["command_rate"] == 50.0
    assert params["mecanum_sim"]["real_time_factor"] == 2.0


def test_the_robot_starts_at_the_start_of_the_reference_facing_its_way() -> None:
    fixed = sim_node_parameters(SimRunOptions(), G, max_wheel_speed_rad_s=6.0, sim_specs=SIM_SPECS)
    assert fixed["mecanum_sim"]["initial_yaw"] == 0.0
    tangent = sim_node_parameters(
        SimRunOptions(heading="tangent"), G, max_wheel_speed_rad_s=6.0, sim_specs=SIM_SPECS
    )
    # x = a sin(wt), y = b sin(2wt) leaves the origin along (a, 2b) = (1, 1): 45 degrees.
    assert tangent["mecanum_sim"]["initial_yaw"] == pytest.approx(math.pi / 4)
    assert tangent["mecanum_sim"]["initial_x"] == pytest.approx(0.0, abs=1e-12)


def test_a_bad_option_is_refused_before_ros_starts() -> None:
    with pytest.raises(ParameterError, match="heading"):
        sim_node_parameters(
            SimRunOptions(heading="sideways"), G, max_wheel_speed_rad_s=6.0, sim_specs=SIM_SPECS
        )
    with pytest.raises(RunOptionsError, match="real-time factor"):
        SimRunOptions(real_time_factor=0.0)


def test_labels_and_output_folders() -> None:
    assert (
        SimRunOptions(trajectory="path/to/route.csv", heading="tangent").label
        == "route-tangent-ground-truth"
    )
    assert default_out_dir("x").parent.name == "runs"


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_progress_on_a_pipe_prints_every_ten_percent() -> None:
    out, clock = io.StringIO(), FakeClock()
    bar = ProgressBar(out, 10.0, clock=clock)
    for k in range(101):
        clock.t = k * 0.01
        bar.update(k * 0.1, "running")
    lines = out.getvalue().splitlines()
    assert len(lines) == 11
    assert "100.0 %" in lines[-1]
    assert "10.0x real time" in lines[-1]


def test_the_controller_reaches_the_tracker_and_lockstep_solves_have_no_time_limit() -> None:
    lockstep = sim_node_parameters(
        SimRunOptions(controller="mpc"), G, max_wheel_speed_rad_s=6.0, sim_specs=SIM_SPECS
    )
    assert lockstep["trajectory_tracker"]["controller"] == "mpc"
    assert lockstep["trajectory_tracker"]["mpc_time_limit"] == 0.0  # deterministic
    paced = SimRunOptions(controller="mpc", lockstep=False)
    params = sim_node_parameters(paced, G, max_wheel_speed_rad_s=6.0, sim_specs=SIM_SPECS)
    assert 0.0 < params["trajectory_tracker"]["mpc_time_limit"] < 1.0 / 50.0
    assert SimRunOptions(controller="mpc").label == "lemniscate-fixed-ground-truth-mpc"
    assert SimRunOptions().label == "lemniscate-fixed-ground-truth"
    assert "servo_time_constant" not in lockstep["trajectory_tracker"]  # ideal: none modelled
    realistic = SimRunOptions(controller="mpc", realism="realistic", seed=1)
    params = sim_node_parameters(
        realistic, G, max_wheel_speed_rad_s=6.0, sim_specs=(*SIM_SPECS, *REALISM_SPECS)
    )
    tracker = params["trajectory_tracker"]
    # robot.yaml's realism: the body's share of the servo's 20 ms lag, the link's mean delay.
    assert tracker["servo_time_constant"] == pytest.approx(0.011)
    assert tracker["servo_dead_time"] == pytest.approx(0.004 + 0.002)
    assert tracker["mpc_rate_weight"] == 0.03
    assert "mpc_rate_weight" not in lockstep["trajectory_tracker"]  # ideal: the default
    with pytest.raises(RunOptionsError, match="controller"):
        SimRunOptions(controller="pid")


def test_realistic_run_builds_the_sim_from_the_plant_and_the_controllers_from_the_config() -> None:
    from pathlib import Path  # noqa: PLC0415

    specs = (
        *SIM_SPECS,
        ParamSpec("realism", "ideal", "", choices=("ideal", "realistic")),
        ParamSpec("seed", -1, "", -1, 2**31 - 1),
    )
    options = SimRunOptions(
        realism="realistic", seed=7, config_path=Path("belief.yaml"), plant_path=Path("plant.yaml")
    )
    params = sim_node_parameters(options, G, max_wheel_speed_rad_s=6.0, sim_specs=specs)
    sim = params["mecanum_sim"]
    assert (sim["realism"], sim["seed"], sim["config_file"]) == ("realistic", 7, "plant.yaml")
    assert params["mecanum_drive"]["wheel_radius"] == 0.05  # the belief's geometry
    assert params["mecanum_drive"]["config_file"] == "belief.yaml"  # and its noise model
    assert options.label.endswith("-realistic-seed7")
    ideal = sim_node_parameters(SimRunOptions(), G, max_wheel_speed_rad_s=6.0, sim_specs=specs)
    assert "realism" not in ideal["mecanum_sim"]  # the node's default: ideal
    with pytest.raises(ValueError, match="realism must be ideal or realistic"):
        SimRunOptions(realism="noisy")
    with pytest.raises(ValueError, match="seed must be >= 0"):
        SimRunOptions(realism="realistic", seed=-2)
