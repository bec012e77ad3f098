"""ROS-native use: launch files, package.xml and the colcon/ament install layout, statically.

The launch files are also run by the real ``ros2 launch``, on a ``colcon build`` of a clean copy
(test/bringup/test_ros_tools.py); here they are checked without ROS tools: they compile, every
executable they name is a console script of this suite in the package ``ros2 run`` looks in, and
every file they name exists. The ament layout of setup.py is checked with ``ament_index_python``.
"""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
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
    # The robot files come from mecanum_description (DEFAULT_ROBOT_CONFIG); any other file a
    # launch file names must exist in one of the packages.
    for name in named_files:
        assert any((ROOT / pkg / name).is_file() for pkg in PYTHON_PACKAGES), name
    assert "DEFAULT_ROBOT_CONFIG" in source, "the launch file does not use the default robot"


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
    assert list((description / "urdf").glob("*.xacro"))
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
        ("mecanum_sim", "mecanum_sim", "real_time_factor"),
        ("mecanum_trajectory", "trajectory_tracker", "exit_when_done"),
        ("mecanum_kinematics", "mecanum_drive", "wheel_radius"),
        ("mecanum_hw", "mecanum_hw", "response_timeout"),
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


def test_every_python_package_has_its_manifest(prefix):
    for package in PYTHON_PACKAGES:
        root = ET.parse(prefix / "share" / package / "package.xml").getroot()
        assert root.findtext("name") == package
        assert root.find("export/build_type").text == "ament_python"
        assert "rclpy" in {e.text for e in root.findall("exec_depend")}


# Import name -> rosdep key (None: no key, see the comments in package.xml; lz4 and zstandard
# come with rosbags, setuptools with colcon; pyarrow and ray are the optional sweep extra).
ROSDEP_KEYS = {
    "numpy": "python3-numpy", "yaml": "python3-yaml", "serial": "python3-serial",
    "matplotlib": "python3-matplotlib", "mujoco": "python3-mujoco-pip",
    "rosbags": "python3-rosbags-pip", "xacro": "xacro", "yourdfpy": None, "evo": None,
    "rclpy": "rclpy", "geometry_msgs": "geometry_msgs", "nav_msgs": "nav_msgs",
    "sensor_msgs": "sensor_msgs", "std_msgs": "std_msgs", "std_srvs": "std_srvs",
    "rosgraph_msgs": "rosgraph_msgs", "diagnostic_msgs": "diagnostic_msgs",
    "rcl_interfaces": "rcl_interfaces", "builtin_interfaces": "builtin_interfaces",
    "ament_index_python": "ament_index_python", "launch": "launch", "launch_ros": "launch_ros",
    "tf2_ros": "tf2_ros", "pytest": "python3-pytest", "hypothesis": "python3-hypothesis",
    "imageio": "python3-imageio", "dynamixel_sdk": "dynamixel_sdk", "setuptools": None,
    "PIL": "python3-pil", "lz4": None, "zstandard": None, "scipy": "python3-scipy",
    "mcap": None, "mcap_ros2": None, "pyarrow": None, "ray": None, "osqp": None,  # pip only
    "threadpoolctl": "python3-threadpoolctl",
}  # fmt: skip
# The suite's packages and the tests' own helper modules (they import one another).
OWN = {*PYTHON_PACKAGES, "helpers", *(p.stem for p in (ROOT / "test").rglob("*.py"))}


def _third_party_imports(paths: list[Path]) -> set[str]:
    found = set()
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            found |= {n.split(".")[0] for n in names}
    return found - set(sys.stdlib_module_names) - OWN - {"__future__"}


def test_package_xml_declares_every_dependency_by_its_rosdep_key():
    root = ET.parse(ROOT / "package.xml").getroot()
    declared = {e.text for e in root if e.tag.endswith("depend")}
    suite = [p for pkg in PYTHON_PACKAGES for p in (ROOT / pkg).rglob("*.py")]
    tests = list((ROOT / "test").rglob("*.py"))
    for module in sorted(_third_party_imports(suite + tests + [ROOT / "setup.py"])):
        assert module in ROSDEP_KEYS, f"{module} is imported: give it a rosdep key here"
        key = ROSDEP_KEYS[module]
        assert key is None or key in declared, f"package.xml does not declare {key} ({module})"
