"""ROS-native use: launch files, package.xml and the colcon/ament install layout.

``launch`` and ``launch_ros`` are not installable here, so the launch files are checked twice:
statically (they compile; every executable they name is a console script of this suite in the
package ``ros2 run`` will look in; every file they name exists) and by running them against a
small stand-in of the launch API, whose ``Node`` records its arguments: every parameter must be
one the node declares, with a value its table accepts.
"""

from __future__ import annotations

import ast
import os
import re
import runpy
import subprocess
import sys
import types
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from ament_index_python.packages import (
    get_package_prefix,
    get_package_share_directory,
    get_packages_with_prefixes,
)

from mecanum_bringup.ament_layout import PYTHON_PACKAGES, console_scripts, script_package
from mecanum_bringup.recorder import RECORDER_PARAMS
from mecanum_hw.driver import HW_PARAMS
from mecanum_kinematics.drive import DRIVE_PARAMS
from mecanum_kinematics.params import validate_value
from mecanum_sim.stepper import SIM_PARAMS
from mecanum_trajectory.tracker import TRACKER_PARAMS

ROOT = Path(__file__).resolve().parents[2]
BRINGUP = ROOT / "mecanum_bringup"
LAUNCH_FILES = sorted((BRINGUP / "launch").glob("*.launch.py"))
SCRIPTS = console_scripts(ROOT / "pyproject.toml")
PARAM_TABLES = {
    "mecanum_sim": SIM_PARAMS,
    "trajectory_tracker": TRACKER_PARAMS,
    "mecanum_drive": DRIVE_PARAMS,
    "mecanum_hw": HW_PARAMS,
    "mecanum_record": RECORDER_PARAMS,
}


def test_there_are_the_two_launch_files():
    assert [p.name for p in LAUNCH_FILES] == ["robot.launch.py", "sim.launch.py"]


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_compiles_and_names_only_suite_executables_and_existing_files(path):
    source = path.read_text()
    compile(source, str(path), "exec")
    tree = ast.parse(source)
    nodes = [
        {k.arg: k.value.value for k in call.keywords if isinstance(k.value, ast.Constant)}
        for call in ast.walk(tree)
        if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "Node"
    ]
    assert nodes, "no Node(...) in the launch file"
    for node in nodes:
        executable, package = node["executable"], node["package"]
        assert executable in SCRIPTS, f"{executable} is not a console script of the suite"
        assert script_package(SCRIPTS[executable]) == package, f"{executable} not in {package}"
    named_files = [
        c.value
        for c in ast.walk(tree)
        if isinstance(c, ast.Constant)
        and isinstance(c.value, str)
        and c.value.endswith((".yaml", ".xacro", ".urdf"))
    ]
    # The default robot comes from mecanum_description (DEFAULT_ROBOT_CONFIG); a file the launch
    # file names itself must exist.
    assert "DEFAULT_ROBOT_CONFIG" in source
    for name in named_files:
        assert (BRINGUP / name).is_file(), f"{name} does not exist under mecanum_bringup/"


class _Recorded:
    """Stand-in for a launch action: keeps its arguments."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration:
    def __init__(self, name: str) -> None:
        self.name = name

    def perform(self, context: dict[str, str]) -> str:
        return context[self.name]


def _stub_launch_api(monkeypatch: pytest.MonkeyPatch) -> None:
    modules = {
        "launch": {"LaunchDescription": _Recorded},
        "launch.actions": {"DeclareLaunchArgument": _Recorded, "OpaqueFunction": _Recorded},
        "launch.substitutions": {"LaunchConfiguration": _LaunchConfiguration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": _Recorded},
    }
    for name, attrs in modules.items():
        module = types.ModuleType(name)
        for key, value in attrs.items():
            setattr(module, key, value)
        monkeypatch.setitem(sys.modules, name, module)


def _launch(path: Path, monkeypatch: pytest.MonkeyPatch, **overrides: str) -> list[_Recorded]:
    _stub_launch_api(monkeypatch)
    namespace = runpy.run_path(str(path))
    description = namespace["generate_launch_description"]()
    (actions,) = description.args
    arguments = {
        a.args[0]: a.kwargs["default_value"] for a in actions if "default_value" in a.kwargs
    }
    unknown = set(overrides) - set(arguments)
    assert not unknown, f"no launch arguments {unknown}"
    (opaque,) = [a for a in actions if "function" in a.kwargs]
    return opaque.kwargs["function"]({**arguments, **overrides})


@pytest.mark.parametrize(
    ("name", "overrides", "expected"),
    [
        (
            "sim.launch.py",
            {},
            ["mecanum_sim", "mecanum_drive", "trajectory_tracker", "mecanum_record"],
        ),
        (
            "sim.launch.py",
            {"lockstep": "true", "odom": "wheel", "record": "false", "trajectory": "square"},
            ["mecanum_sim", "mecanum_drive", "trajectory_tracker"],
        ),
        (
            "robot.launch.py",
            {},
            ["mecanum_hw", "mecanum_drive", "trajectory_tracker", "mecanum_record"],
        ),
        ("robot.launch.py", {"start": "false", "record": "false"}, ["mecanum_hw", "mecanum_drive"]),
    ],
)
def test_launch_file_parameters_are_declared_by_their_nodes(monkeypatch, name, overrides, expected):
    nodes = _launch(BRINGUP / "launch" / name, monkeypatch, **overrides)
    assert [n.kwargs["executable"] for n in nodes] == expected
    for node in nodes:
        executable = node.kwargs["executable"]
        specs = {s.name: s for s in PARAM_TABLES[executable]}
        for params in node.kwargs["parameters"]:
            for key, value in params.items():
                if key == "use_sim_time":
                    assert value is True
                    continue
                assert key in specs, f"{executable} declares no parameter {key}"
                validate_value(specs[key], value)  # raises on a value the node refuses
    tracker = next((n for n in nodes if n.kwargs["executable"] == "trajectory_tracker"), None)
    if tracker is not None and name == "sim.launch.py":
        params = tracker.kwargs["parameters"][0]
        wheel = overrides.get("odom") == "wheel"
        assert params["odom_topic"] == ("odom" if wheel else "ground_truth/odom")
        assert params["command_on_odometry"] is (overrides.get("lockstep") == "true")


def test_package_xml_is_format_3_ament_python_with_the_ros_dependencies():
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "mecanum"
    version = re.search(r'^version = "([^"]+)"', (ROOT / "pyproject.toml").read_text(), re.M)
    assert version is not None and root.findtext("version") == version.group(1)
    assert root.find("export/build_type").text == "ament_python"
    depends = {e.text for e in root.findall("exec_depend")}
    for needed in (
        "rclpy", "geometry_msgs", "nav_msgs", "sensor_msgs", "std_msgs", "std_srvs",
        "rosgraph_msgs", "diagnostic_msgs", "python3-numpy", "python3-yaml", "python3-serial",
    ):  # fmt: skip
        assert needed in depends, needed


@pytest.fixture(scope="module")
def prefix(tmp_path_factory):
    """Install the data files of setup.py (the same logic colcon runs) into a temp prefix."""
    base = tmp_path_factory.mktemp("ament")
    prefix = base / "install"
    env = {**os.environ, "MECANUM_AMENT_GENERATED": str(base / "generated")}
    done = subprocess.run(
        [sys.executable, str(ROOT / "setup.py"), "-q", "install_data", "-d", str(prefix)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return prefix


def test_installed_layout_is_found_by_ament_index(prefix, monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    found = get_packages_with_prefixes()
    for package in ("mecanum", *PYTHON_PACKAGES):
        assert found[package] == str(prefix)
        assert get_package_prefix(package) == str(prefix)
    share = Path(get_package_share_directory("mecanum_bringup"))
    assert (share / "launch" / "sim.launch.py").is_file()
    assert (share / "launch" / "robot.launch.py").is_file()
    description = Path(get_package_share_directory("mecanum_description"))
    assert (description / "config" / "robot.yaml").is_file()
    assert (description / "urdf" / "mecanum.urdf.xacro").is_file()
    assert (Path(get_package_share_directory("mecanum")) / "package.xml").is_file()


def test_every_console_script_has_a_ros2_run_launcher(prefix):
    for name, target in SCRIPTS.items():
        launcher = prefix / "lib" / script_package(target) / name
        assert launcher.is_file(), launcher
        assert os.access(launcher, os.X_OK), f"{launcher} is not executable"
        source = launcher.read_text()
        assert source.startswith("#!/usr/bin/env python3\n")
        compile(source, str(launcher), "exec")
        module, _, function = target.partition(":")
        assert f"from {module} import {function}" in source
    sim = prefix / "lib" / "mecanum_sim" / "mecanum_sim"
    assert sim.is_file()  # what `ros2 run mecanum_sim mecanum_sim` executes


@pytest.mark.parametrize(
    ("package", "script", "expected"),
    [
        ("mecanum_bringup", "mecanum_record", "--storage"),
        ("mecanum_bringup", "mecanum-analyze", "--thesis"),
    ],
)
def test_launchers_run(prefix, package, script, expected):
    done = subprocess.run(
        [sys.executable, str(prefix / "lib" / package / script), "--help"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert expected in done.stdout


def test_the_sim_launcher_imports_the_sim_node(prefix):
    # Importing (not running: mecanum_sim has no --help) the launcher's entry point.
    code = (
        "import runpy, sys\n"
        "import mecanum_sim.sim_node as node\n"
        "node.main = lambda: 0\n"
        f"runpy.run_path({str(prefix / 'lib' / 'mecanum_sim' / 'mecanum_sim')!r}, run_name='x')\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False
    )
    assert done.returncode == 0, done.stderr
