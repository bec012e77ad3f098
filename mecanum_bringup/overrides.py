"""``--set KEY=VALUE``: one override of a robot YAML field or of a node parameter for a run.

A key whose first part names a node of the run (``trajectory_tracker.kp``,
``mecanum_drive.cmd_timeout``, ``mecanum_sim.publish_rate``) sets that node's parameter; any
other dotted key names a field of the robot YAML (``servo.velocity_gain_per_rad_s``,
``wheel.radius_m``). Robot fields are written into a copy of the robot YAML in the run's folder
(the simulator, the URDF and the controllers then all read the changed robot), so a run's folder
says exactly which robot it ran.

Pure: PyYAML only (no rclpy, no MuJoCo).
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from mecanum_bringup.errors import RunError
from mecanum_bringup.run_plan import SIM_NODES, SimRunOptions
from mecanum_description.robot import DEFAULT_ROBOT_CONFIG, load_robot_config
from mecanum_kinematics.params import ParamSpec, ParamValue, validate_value

ROBOT_FILE_NAME = "robot.yaml"
"""Name of the changed robot YAML written into a run's folder."""


@dataclass(frozen=True)
class Overrides:
    """The ``--set`` items of one run, split by target.

    Attributes:
        robot: Dotted robot YAML field -> value (``servo.velocity_gain_per_rad_s`` -> 0.5).
        nodes: Node name -> parameter name -> value.
    """

    robot: Mapping[str, object] = field(default_factory=dict)
    nodes: Mapping[str, Mapping[str, object]] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return bool(self.robot) or any(self.nodes.values())


def parse_value(text: str) -> object:
    """A value as YAML reads it: ``1`` an int, ``0.5`` a float, ``true`` a bool, ``[1, 2]`` a list.

    Raises:
        RunError: The text is not valid YAML.
    """
    try:
        value = yaml.safe_load(text) if text.strip() else ""
    except yaml.YAMLError as err:
        msg = f"--set value {text!r} is not a valid YAML value: {err}"
        raise RunError(msg) from err
    if isinstance(value, str):  # YAML 1.1 reads 1e-3 (no dot) as a string
        for number in (int, float):
            try:
                return number(value)
            except ValueError:
                pass
    return value


def parse_assignment(text: str) -> tuple[str, object]:
    """``KEY=VALUE`` -> (key, value).

    Raises:
        RunError: No ``=``, an empty key, or a bad value.
    """
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        msg = f"--set wants KEY=VALUE (e.g. servo.velocity_gain_per_rad_s=0.5), got {text!r}"
        raise RunError(msg)
    if any(not part for part in key.split(".")):
        msg = f"--set key {key!r} has an empty part"
        raise RunError(msg)
    return key, parse_value(value)


def split_overrides(items: Iterable[tuple[str, object]]) -> Overrides:
    """Sort ``(key, value)`` pairs into robot YAML fields and node parameters.

    Raises:
        RunError: A node key without a parameter name, or one key given twice.
    """
    robot: dict[str, object] = {}
    nodes: dict[str, dict[str, object]] = {}
    seen: set[str] = set()
    for key, value in items:
        if key in seen:
            msg = f"--set {key} is given twice"
            raise RunError(msg)
        seen.add(key)
        node, _, name = key.partition(".")
        if node in SIM_NODES:
            if not name or "." in name:
                msg = f"--set {key}: a node parameter is NODE.PARAMETER (e.g. {node}.kp)"
                raise RunError(msg)
            nodes.setdefault(node, {})[name] = value
        else:
            robot[key] = value
    return Overrides(robot=robot, nodes=nodes)


def node_parameters(
    overrides: Overrides, tables: Mapping[str, tuple[ParamSpec, ...]]
) -> dict[str, dict[str, ParamValue]]:
    """The node overrides checked against each node's parameter table, in the parameters' types.

    An int given for a float parameter becomes a float (ROS would refuse it otherwise).

    Args:
        overrides: The run's overrides.
        tables: Node name -> its parameter table.

    Raises:
        RunError: An unknown node or parameter; ``ParameterError``: a value the node refuses.
    """
    out: dict[str, dict[str, ParamValue]] = {}
    for node, values in overrides.nodes.items():
        if node not in tables:
            msg = f"--set {node}.*: no such node; nodes: {', '.join(sorted(tables))}"
            raise RunError(msg)
        specs = {spec.name: spec for spec in tables[node]}
        checked: dict[str, ParamValue] = {}
        for name, value in values.items():
            if name not in specs:
                msg = f"--set {node}.{name}: {node} has no parameter {name!r}"
                raise RunError(msg)
            checked[name] = validate_value(specs[name], value)
        out[node] = checked
    return out


def _set_field(data: dict[str, Any], key: str, value: object, source: Path) -> None:
    parts = key.split(".")
    target: Any = data
    for depth, part in enumerate(parts[:-1]):
        if not isinstance(target, dict) or part not in target:
            where = ".".join(parts[: depth + 1])
            have = ", ".join(sorted(target)) if isinstance(target, dict) else "none"
            msg = f"--set {key}: {source} has no section {where!r} (it has: {have})"
            raise RunError(msg)
        target = target[part]
    last = parts[-1]
    if not isinstance(target, dict) or last not in target:
        have = ", ".join(sorted(target)) if isinstance(target, dict) else "none"
        msg = f"--set {key}: {source} has no field {key!r} (beside it: {have})"
        raise RunError(msg)
    target[last] = value


def robot_yaml_with(overrides: Mapping[str, object], base: Path | None = None) -> str:
    """The text of the robot YAML ``base`` with the dotted fields changed.

    Only fields that exist in ``base`` can be set (a typo must not pass silently).

    Raises:
        RunError: ``base`` cannot be read, or a key names no field of it.
    """
    source = base or DEFAULT_ROBOT_CONFIG
    try:
        data = yaml.safe_load(source.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as err:
        msg = f"cannot read robot config {source}: {err}"
        raise RunError(msg) from err
    if not isinstance(data, dict):
        msg = f"robot config {source} is not a mapping"
        raise RunError(msg)
    changed = copy.deepcopy(data)
    for key, value in overrides.items():
        _set_field(changed, key, value, source)
    head = "".join(f"#   {k} = {v!r}\n" for k, v in overrides.items())
    return (
        f"# {source} with these fields changed (mecanum-bringup --set):\n{head}"
        + yaml.safe_dump(changed, sort_keys=False)
    )


def write_robot_config(overrides: Mapping[str, object], base: Path | None, out_dir: Path) -> Path:
    """Write the changed robot YAML to ``out_dir/robot.yaml`` (a new file) and check it.

    Raises:
        RunError: A key names no field, or the file exists.
        RobotConfigError: The robot YAML refuses a value.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / ROBOT_FILE_NAME
    if path.exists():
        msg = f"{path} exists already: choose another --out (nothing was overwritten)"
        raise RunError(msg)
    path.write_text(robot_yaml_with(overrides, base), encoding="utf-8")
    load_robot_config(path)  # a bad value fails here, naming the field and the file
    return path


def sim_node_tables() -> dict[str, tuple[ParamSpec, ...]]:
    """The parameter tables of a simulated run's nodes (imports MuJoCo)."""
    from mecanum_kinematics.drive import DRIVE_PARAMS  # noqa: PLC0415
    from mecanum_sim.stepper import SIM_PARAMS  # noqa: PLC0415 (loads MuJoCo)
    from mecanum_trajectory.tracker import TRACKER_PARAMS  # noqa: PLC0415

    return {
        "mecanum_sim": SIM_PARAMS,
        "mecanum_drive": DRIVE_PARAMS,
        "trajectory_tracker": TRACKER_PARAMS,
    }


def apply_overrides(
    options: SimRunOptions,
    assignments: Iterable[str],
    out_dir: Path,
    *,
    tables: Mapping[str, tuple[ParamSpec, ...]],
) -> SimRunOptions:
    """``options`` with the ``--set KEY=VALUE`` items applied.

    Robot fields go into ``out_dir/robot.yaml`` (based on ``options.config_path``), which the run
    then uses; node parameters go into ``options.node_overrides``.

    Args:
        options: The run without overrides.
        assignments: ``KEY=VALUE`` texts.
        out_dir: The run's folder.
        tables: Node name -> parameter table (the simulator's comes from ``mecanum_sim``).

    Raises:
        RunError: A bad key or value; ``RobotConfigError``/``ParameterError``: a value refused.
    """
    overrides = split_overrides(parse_assignment(a) for a in assignments)
    if not overrides:
        return options
    config = options.config_path
    if overrides.robot:
        config = write_robot_config(overrides.robot, options.config_path, out_dir)
    return replace(options, config_path=config, node_overrides=node_parameters(overrides, tables))
