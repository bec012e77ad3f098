"""What a run of the runner is: options, and the parameters every node of the graph gets.

Pure: no rclpy. The runner (``mecanum_bringup.runner``) turns a :class:`SimRunOptions` into node
parameters with :func:`sim_node_parameters`; every value is checked against the node's own
parameter table before ROS starts, so a bad option fails with one line, not half a graph.
"""

from __future__ import annotations

import enum
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path

from mecanum_bringup.errors import RunOptionsError
from mecanum_description.interfaces import GROUND_TRUTH_ODOM, ODOM
from mecanum_description.robot import DEFAULT_XACRO, RobotConfig, load_robot_config
from mecanum_description.urdf import urdf_text
from mecanum_kinematics.drive import DRIVE_PARAMS
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.odometry import OdometryCalibration
from mecanum_kinematics.params import ParamSpec, ParamValue, validate_all
from mecanum_kinematics.urdf import geometry_from_urdf
from mecanum_trajectory.tracker import TRACKER_PARAMS, TrackerParams
from mecanum_trajectory.trajectories import Trajectory

NodeParameters = dict[str, dict[str, ParamValue]]

THESIS_TRAJECTORIES: tuple[str, ...] = ("lemniscate", "square", "circle")
"""The thesis's benchmark set, in the order of its Tables II-IV."""


SIM_NODES: tuple[str, ...] = ("mecanum_sim", "mecanum_drive", "trajectory_tracker")
"""The nodes of a simulated run whose parameters a run may override (the recorder has none)."""


class OdomSource(enum.Enum):
    """Which odometry the tracker follows."""

    GROUND_TRUTH = "ground-truth"
    """The simulator's true pose (``/ground_truth/odom``): simulation only."""
    WHEEL = "wheel"
    """Wheel odometry from ``mecanum_drive`` (``/odom``): what the real robot has."""
    FUSED = "fused"
    """The wheel + IMU Kalman filter of ``mecanum_drive`` (``/odom``, ``odom_source: fused``)."""

    @property
    def topic(self) -> str:
        """The odometry topic the tracker subscribes to."""
        return GROUND_TRUTH_ODOM.name if self is OdomSource.GROUND_TRUTH else ODOM.name


_NAMESPACE = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]*)+")


def check_namespace(namespace: str) -> None:
    """Refuse a namespace ROS would refuse (``/r1`` and ``/lab/r1`` are fine, empty is none).

    Raises:
        RunOptionsError: Not of the form ``/name[/name...]``.
    """
    if namespace and not _NAMESPACE.fullmatch(namespace):
        msg = (
            f"namespace {namespace!r} is not a ROS namespace: /name[/name...], names of letters, "
            "digits and _ not starting with a digit"
        )
        raise RunOptionsError(msg)


@dataclass(frozen=True)
class SimRunOptions:
    """One simulated run.

    Attributes:
        trajectory: ``lemniscate``, ``circle``, ``square`` or a waypoint file (.csv/.yaml).
        heading: ``fixed`` or ``tangent``.
        odom: Odometry the tracker follows.
        lockstep: Step the simulation only when the command for the last state has arrived
            (deterministic, as fast as possible); False: paced by ``real_time_factor``.
        real_time_factor: Paced mode: simulated seconds per wall second.
        laps: Laps of the trajectory.
        rate_hz: State publishing rate of the simulator = control rate in lockstep, Hz.
        config_path: Robot YAML (None: the default robot).
        start_delay_s: Time between the first odometry and the start of the trajectory, s.
        storage: Bag storage, ``mcap`` or ``sqlite3``.
        tracker_overrides: Extra ``trajectory_tracker`` parameters (gains, trajectory sizes).
        realism: ``ideal`` or ``realistic`` (the robot YAML's ``realism:`` section).
        seed: Realistic: the robot as built is drawn with this seed (None: the nominal robot).
        plant_path: Robot YAML the simulator is built from (None: ``config_path``, what the
            drive and the tracker believe).
        namespace: ROS namespace of the whole graph (``/r1``; empty: none), so that several
            robots share one ROS domain; their topics and bags stay apart.
        controller: The tracker's control law, ``feedback`` or ``mpc``.
        node_overrides: Node name (``mecanum_sim``, ``mecanum_drive``, ``trajectory_tracker``)
            -> parameters set last, over what the run derives (``mecanum-bringup sim --set``).
    """

    trajectory: str = "lemniscate"
    heading: str = "fixed"
    odom: OdomSource = OdomSource.GROUND_TRUTH
    lockstep: bool = True
    real_time_factor: float = 1.0
    laps: int = 1
    rate_hz: float = 50.0
    config_path: Path | None = None
    start_delay_s: float = 0.5
    storage: str = "mcap"
    tracker_overrides: Mapping[str, ParamValue] = field(default_factory=dict)
    realism: str = "ideal"
    seed: int | None = None
    plant_path: Path | None = None
    namespace: str = ""
    controller: str = "feedback"
    node_overrides: Mapping[str, Mapping[str, ParamValue]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_namespace(self.namespace)
        if self.controller not in ("feedback", "mpc"):
            msg = f"controller must be feedback or mpc, got {self.controller!r}"
            raise RunOptionsError(msg)
        if self.realism not in ("ideal", "realistic"):
            msg = f"realism must be ideal or realistic, got {self.realism!r}"
            raise RunOptionsError(msg)
        if self.seed is not None and self.seed < 0:
            msg = f"seed must be >= 0, got {self.seed!r}"
            raise RunOptionsError(msg)
        unknown = sorted(set(self.node_overrides) - set(SIM_NODES))
        if unknown:
            msg = f"no node {', '.join(unknown)} in a simulated run: one of {', '.join(SIM_NODES)}"
            raise RunOptionsError(msg)
        if not (math.isfinite(self.real_time_factor) and self.real_time_factor > 0.0):
            msg = f"real-time factor must be > 0, got {self.real_time_factor!r}"
            raise RunOptionsError(msg)
        if self.laps < 1:
            msg = f"laps must be >= 1, got {self.laps!r}"
            raise RunOptionsError(msg)
        if self.storage not in ("mcap", "sqlite3"):
            msg = f"storage must be mcap or sqlite3, got {self.storage!r}"
            raise RunOptionsError(msg)

    @property
    def label(self) -> str:
        """Short name of the run, used for its output folder."""
        name = Path(self.trajectory).stem if _is_file(self.trajectory) else self.trajectory
        label = f"{name}-{self.heading}-{self.odom.value}"
        if self.realism != "ideal":
            label += "-realistic" + ("" if self.seed is None else f"-seed{self.seed}")
        return label if self.controller == "feedback" else f"{label}-{self.controller}"


def _is_file(trajectory: str) -> bool:
    return trajectory.endswith((".csv", ".yaml", ".yml"))


BODY_LAG_SHARE = 0.55
"""The realistic robot's body follows a wheel-speed step with this share of the servo's lag.

Fitted to the mean body twist per 50 Hz period after small steps (x and y, seeds 0-2, 2026-12-22):
the link's dead time, then an 11 ms lag behind the servos' 20 ms; the rollers' overshoot (the
ideal robot's body moves 96 % of a step in its first period) makes up the rest."""

REALISTIC_RATE_WEIGHT = 0.03
"""The MPC's rate weight on the realistic robot. The ideal robot needs 0.3 against the 25 Hz
ring of its undamped rollers; behind the servo's lag, with the dead time and the lag modelled,
0.03 rejects more of the rollers' 2-8 Hz ripple (bench/mpc_compare.py, seeds 0-4)."""


def _servo_model(options: SimRunOptions) -> dict[str, ParamValue]:
    """The response the MPC models: the believed robot's realistic servo and link, else none.

    Lockstep compensates no latency, but the link still delays each command by its fixed part
    and, on average, half its jitter before the servos see it: that is the dead time.
    """
    if options.realism == "ideal" or options.controller != "mpc":
        return {}
    from mecanum_description.robot import load_realism_profile  # noqa: PLC0415

    profile = load_realism_profile(options.config_path)
    link = profile.link
    return {
        "servo_time_constant": BODY_LAG_SHARE * profile.servo.time_constant_s,
        "servo_dead_time": link.command_latency_s + 0.5 * link.command_jitter_s,
        "mpc_rate_weight": REALISTIC_RATE_WEIGHT,
    }


def default_out_dir(label: str, *, root: Path = Path("runs"), now: datetime | None = None) -> Path:
    """``runs/<UTC time>-<label>``: a new folder per run, so nothing is overwritten."""
    stamp = (now or datetime.now(timezone.utc)).strftime("%Y%m%d-%H%M%S")
    return root / f"{stamp}-{label}"


def reference_of(tracker: Mapping[str, ParamValue]) -> Trajectory:
    """The trajectory a ``trajectory_tracker`` with these parameters follows (limits applied)."""
    return TrackerParams.from_values(tracker).reference()


def _start_pose(tracker: dict[str, ParamValue]) -> dict[str, ParamValue]:
    """``initial_x/y/yaw`` of the start of the tracker's trajectory."""
    x, y, yaw = (float(v) for v in reference_of(tracker).sample(0.0).pose)
    return {"initial_x": x, "initial_y": y, "initial_yaw": yaw}


def _check(specs: tuple[ParamSpec, ...], values: dict[str, ParamValue]) -> dict[str, ParamValue]:
    """Validate the values the runner sets (the nodes' defaults fill the rest)."""
    validate_all(specs, values)
    return values


def _odometry_params(calibration: OdometryCalibration | None) -> dict[str, ParamValue]:
    """The drive's odometry: calibrated per axis, heading from the IMU (sim and robot have one).

    The heading changes come from the IMU's orientation, which the OpenCR (and the simulator)
    integrate on board at their own rate: better than the trapezoid of the 50 Hz gyro samples.
    """
    c = calibration or OdometryCalibration()
    return {
        "odom_scale_x": c.scale_x,
        "odom_scale_y": c.scale_y,
        "odom_scale_yaw": c.scale_yaw,
        "use_imu_heading": True,
        "imu_heading": "orientation",
    }


def sim_node_parameters(
    options: SimRunOptions,
    geometry: MecanumGeometry,
    *,
    max_wheel_speed_rad_s: float,
    sim_specs: tuple[ParamSpec, ...],
    odometry_calibration: OdometryCalibration | None = None,
) -> NodeParameters:
    """Parameters of ``mecanum_sim``, ``mecanum_drive`` and ``trajectory_tracker`` for a run.

    The drive and the tracker get the wheel radius and spacing of the same URDF the simulator is
    built from, so the controller's and the simulator's geometry cannot disagree.

    Args:
        options: The run.
        geometry: Geometry read from the robot description.
        max_wheel_speed_rad_s: The servos' velocity limit from the robot YAML.
        sim_specs: The simulator node's parameter table (passed in so that this module does not
            import MuJoCo).
        odometry_calibration: The wheel odometry's factors (the robot YAML's ``odometry:``).

    Raises:
        ParameterError: An option gives a parameter a value its node refuses.
    """
    lockstep = options.lockstep
    geometry_params: dict[str, ParamValue] = {
        "wheel_radius": geometry.wheel_radius,
        "lx": geometry.lx,
        "ly": geometry.ly,
    }
    sim: dict[str, ParamValue] = {
        "publish_rate": options.rate_hz,
        "lockstep": lockstep,
        "real_time_factor": options.real_time_factor,
    }
    plant = options.plant_path if options.plant_path is not None else options.config_path
    if plant is not None:
        sim["config_file"] = str(plant)
    if options.realism != "ideal":
        sim["realism"] = options.realism
        sim["seed"] = -1 if options.seed is None else options.seed
    drive: dict[str, ParamValue] = {
        **geometry_params,
        "wheel_radius_scale": list(geometry.wheel_radius_scale),
        "max_wheel_speed": max_wheel_speed_rad_s,
        "use_stamped_cmd_vel": True,
        # In lockstep every command answers one state; repeats would only be ignored.
        "command_rate": 0.0 if lockstep else options.rate_hz,
        **_odometry_params(odometry_calibration),
        "odom_source": "fused" if options.odom is OdomSource.FUSED else "wheels",
    }
    if options.config_path is not None:  # the belief's noise model (not the plant's)
        drive["config_file"] = str(options.config_path)
    tracker: dict[str, ParamValue] = {
        **geometry_params,
        "max_wheel_speed": max_wheel_speed_rad_s,
        "trajectory": options.trajectory,
        "heading": options.heading,
        "laps": options.laps,
        "odom_topic": options.odom.topic,
        "use_stamped_cmd_vel": True,
        "command_on_odometry": lockstep,
        # Lockstep applies the command for state t_k from t_k on: no latency to compensate.
        # Paced, the command arrives about one control period after the state it answers.
        "latency": 0.0 if lockstep else 1.0 / options.rate_hz,
        "controller": options.controller,
        # A wall-clock limit on a solve would make lockstep runs depend on the machine's load.
        "mpc_time_limit": 0.0 if lockstep else 0.75 / options.rate_hz,
        **_servo_model(options),
        "start_delay": options.start_delay_s,
        "control_rate": options.rate_hz,
        **dict(options.tracker_overrides),
        **dict(options.node_overrides.get("trajectory_tracker", {})),
    }
    # The robot starts where the reference starts, facing its way (as a robot put down at the
    # start of a course would): a tangent-heading lemniscate starts 45 degrees off the x axis.
    # The odometry starts there too, so that the odometry frame is the world frame.
    start = _start_pose(tracker)
    sim.update(start)
    drive.update(start)
    # Explicit overrides win over everything derived (a start pose set by hand included).
    sim.update(options.node_overrides.get("mecanum_sim", {}))
    drive.update(options.node_overrides.get("mecanum_drive", {}))
    return {
        "mecanum_sim": _check(sim_specs, sim),
        "mecanum_drive": _check(DRIVE_PARAMS, drive),
        "trajectory_tracker": _check(TRACKER_PARAMS, tracker),
    }


@dataclass(frozen=True)
class HwRunOptions:
    """One run on the real robot (or on ``virtual_opencr``).

    Attributes:
        trajectory: ``lemniscate``, ``circle``, ``square`` or a waypoint file (.csv/.yaml).
        heading: ``fixed`` or ``tangent``.
        port: Serial port of the OpenCR (a device path or a pyserial URL).
        laps: Laps of the trajectory.
        rate_hz: Control rate of the tracker and the drive, Hz.
        poll_rate_hz: Serial poll rate of ``mecanum_hw``, Hz.
        config_path: Robot YAML (None: the default robot).
        start_delay_s: Time between the first odometry and the start of the trajectory, s.
        storage: Bag storage, ``mcap`` or ``sqlite3``.
        tracker_overrides: Extra ``trajectory_tracker`` parameters.
    """

    trajectory: str = "circle"
    heading: str = "fixed"
    port: str = "/dev/ttyACM0"
    laps: int = 1
    rate_hz: float = 50.0
    poll_rate_hz: float = 100.0
    config_path: Path | None = None
    start_delay_s: float = 2.0
    storage: str = "mcap"
    tracker_overrides: Mapping[str, ParamValue] = field(default_factory=dict)

    @property
    def label(self) -> str:
        """Short name of the run, used for its output folder."""
        name = Path(self.trajectory).stem if _is_file(self.trajectory) else self.trajectory
        return f"hw-{name}-{self.heading}"


def hw_node_parameters(
    options: HwRunOptions,
    geometry: MecanumGeometry,
    *,
    max_wheel_speed_rad_s: float,
    hw_specs: tuple[ParamSpec, ...],
    odometry_calibration: OdometryCalibration | None = None,
) -> NodeParameters:
    """Parameters of ``mecanum_hw``, ``mecanum_drive`` and ``trajectory_tracker`` on the robot.

    The tracker follows wheel odometry (the real robot has no ground truth) on a timer.

    Raises:
        ParameterError: An option gives a parameter a value its node refuses.
    """
    geometry_params: dict[str, ParamValue] = {
        "wheel_radius": geometry.wheel_radius,
        "lx": geometry.lx,
        "ly": geometry.ly,
        "max_wheel_speed": max_wheel_speed_rad_s,
    }
    hw: dict[str, ParamValue] = {
        "port": options.port,
        "rate": options.poll_rate_hz,
        "max_wheel_speed": max_wheel_speed_rad_s,
    }
    drive: dict[str, ParamValue] = {
        **geometry_params,
        "wheel_radius_scale": list(geometry.wheel_radius_scale),
        "use_stamped_cmd_vel": True,
        "command_rate": options.rate_hz,
        **_odometry_params(odometry_calibration),
    }
    if options.config_path is not None:
        drive["config_file"] = str(options.config_path)
    tracker: dict[str, ParamValue] = {
        **geometry_params,
        "trajectory": options.trajectory,
        "heading": options.heading,
        "laps": options.laps,
        "odom_topic": ODOM.name,
        "use_stamped_cmd_vel": True,
        "command_on_odometry": False,
        "latency": 1.0 / options.rate_hz,
        "control_rate": options.rate_hz,
        "start_delay": options.start_delay_s,
        **dict(options.tracker_overrides),
    }
    # The robot is put down at the start of the course, facing its way: its odometry starts
    # at the reference's start pose.
    drive.update(_start_pose(tracker))
    return {
        "mecanum_hw": _check(hw_specs, hw),
        "mecanum_drive": _check(DRIVE_PARAMS, drive),
        "trajectory_tracker": _check(TRACKER_PARAMS, tracker),
    }


def robot_description(config_path: Path | None) -> tuple[RobotConfig, MecanumGeometry]:
    """The robot YAML and the geometry of the URDF the simulator is built from.

    Raises:
        RobotConfigError: The YAML is missing or has a bad field.
        GeometryError: The description does not expand or describes no Mecanum base.
    """
    robot = load_robot_config(config_path)
    # The geometry of the very URDF the simulator is built from (the one source of truth).
    geometry = geometry_from_urdf(
        urdf_text(DEFAULT_XACRO, xacro_args={"config_file": str(robot.path.resolve())})
    )
    return robot, geometry


def usable_wheel_speed_rad_s(robot: RobotConfig) -> float:
    """The fastest a wheel really turns: the velocity limit, or the motor's no-load speed.

    At 11.1 V the XL430 tops out at 57 rpm (5.97 rad/s), below its 6.36 rad/s velocity limit; a
    drive allowed up to the limit would ask for speeds the servo cannot give, and a motion
    combining driving and turning would then come out bent.
    """
    return min(robot.servo.velocity_limit_rad_s, robot.servo.no_load_speed_rad_s)


def odometry_calibration_of(robot: RobotConfig) -> OdometryCalibration:
    """The robot YAML's ``odometry:`` factors (``mecanum-bringup calibrate --write``)."""
    o = robot.odometry
    return OdometryCalibration(o.scale_x, o.scale_y, o.scale_yaw)


def _believed_geometry(config_path: Path | None) -> tuple[RobotConfig, MecanumGeometry]:
    """The robot YAML and the geometry the drive believes.

    The URDF's, with the per-wheel radii of the ``odometry:`` section (``identify --write``).
    """
    robot, geometry = robot_description(config_path)
    return robot, replace(geometry, wheel_radius_scale=robot.odometry.wheel_radius_scale)


def plan_sim_run(options: SimRunOptions, *, sim_specs: tuple[ParamSpec, ...]) -> NodeParameters:
    """Node parameters of a simulated run of the robot described by ``options.config_path``.

    Used by the runner and by ``launch/sim.launch.py``, so both start the same graph.
    """
    robot, geometry = _believed_geometry(options.config_path)
    params = sim_node_parameters(
        options,
        geometry,
        max_wheel_speed_rad_s=usable_wheel_speed_rad_s(robot),
        sim_specs=sim_specs,
        odometry_calibration=odometry_calibration_of(robot),
    )
    if options.namespace:  # frames of a second robot: r1/odom, r1/base_link, ...
        prefix = options.namespace.strip("/") + "/"
        for values in params.values():
            values["frame_prefix"] = prefix
    return params


def plan_hw_run(options: HwRunOptions, *, hw_specs: tuple[ParamSpec, ...]) -> NodeParameters:
    """Node parameters of a run on the real robot (runner and ``launch/robot.launch.py``)."""
    robot, geometry = _believed_geometry(options.config_path)
    return hw_node_parameters(
        options,
        geometry,
        max_wheel_speed_rad_s=usable_wheel_speed_rad_s(robot),
        hw_specs=hw_specs,
        odometry_calibration=odometry_calibration_of(robot),
    )
