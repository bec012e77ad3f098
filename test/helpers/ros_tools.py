"""The real ROS 2 tools for tests: colcon from PyPI, ``ros2 launch``/``ros2 run`` from the vendored
jazzy sources, in one virtual environment built once per test session.

What a user has on Ubuntu 24.04 with ROS 2 Jazzy, assembled without apt:

* ``colcon-core``, ``colcon-ros``, ``colcon-python-setup-py``, ``colcon-bash``,
  ``colcon-package-information``, ``colcon-library-path``, ``ros-jazzy-ament-package`` from PyPI;
* ``launch``, ``launch_xml``, ``launch_yaml``, ``launch_ros``, ``ros2launch``, ``ros2cli``,
  ``ros2run``, ``ros2pkg``, ``ros2node``, ``ros2topic``, ``ros2param``, ``ros2service`` and
  ``rosidl_runtime_py`` (jazzy branches, ``../shared/vendor/ros2-jazzy/``) with
  ``pip install --no-deps``, plus ``osrf-pycommon`` and ``lark`` from PyPI;
* ``composition_interfaces`` (``launch_ros`` imports it; no wheel exists): its Python code is
  generated from the vendored ``.srv`` files by the real rosidl generators that come with the
  ROS wheels (``rosidl_adapter`` translates to IDL, ``rosidl_generator_py`` writes the message
  classes). Its C type support is not compiled, so ``LoadComposableNodes`` (loading a component
  into a container) would fail; the suite's launch files start plain processes only.

The venv sees the test interpreter's packages (rclpy and the message wheels, numpy, MuJoCo...)
through a ``.pth`` file, the way a ROS install's Python sees ``/opt/ros/jazzy``; the ROS wheels'
prefix (``sys.prefix``) stands in for ``/opt/ros/jazzy`` as ``AMENT_PREFIX_PATH``. The suite
itself is NOT visible there: it comes from the colcon install only.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
VENDOR = Path(os.environ.get("MECANUM_VENDOR_DIR", REPO.parent / "shared" / "vendor"))
ROS2_JAZZY = VENDOR / "ros2-jazzy"
COLCON_PACKAGES = (
    "colcon-core",
    "colcon-ros",
    "colcon-python-setup-py",
    "colcon-bash",
    "colcon-package-information",
    "colcon-library-path",
    "ros-jazzy-ament-package",
    "osrf-pycommon",
    "lark",
)
VENDORED = (
    "launch/launch",
    "launch/launch_xml",
    "launch/launch_yaml",
    "launch_ros/launch_ros",
    "launch_ros/ros2launch",
    "ros2cli/ros2cli",
    "ros2cli/ros2run",
    "ros2cli/ros2pkg",
    "ros2cli/ros2node",
    "ros2cli/ros2topic",
    "ros2cli/ros2param",
    "ros2cli/ros2service",
    "rosidl_runtime_py",
)
COMPOSITION = ROS2_JAZZY / "rcl_interfaces" / "composition_interfaces"


@dataclass(frozen=True)
class RosTools:
    """The tools venv.

    Attributes:
        venv: Its directory (``bin/colcon``, ``bin/ros2``, ``bin/python3``).
        env: The environment to run the tools in: PATH with the venv first, AMENT_PREFIX_PATH
            set to the ROS wheels' prefix (what ``/opt/ros/jazzy/setup.bash`` would set).
    """

    venv: Path
    env: dict[str, str]

    def run(
        self, args: list[str], *, cwd: Path, timeout: float = 300.0, setup: Path | None = None
    ) -> subprocess.CompletedProcess[str]:
        """Run a command (``setup``: source this ``install/setup.bash`` first, as a user does)."""
        command = " ".join(_quote(a) for a in args)
        if setup is not None:
            command = f"source {_quote(str(setup))} && {command}"
        return subprocess.run(
            ["bash", "-c", command],
            cwd=cwd,
            env=self.env,
            capture_output=True,
            text=True,
            timeout=timeout,
            check=False,
        )


def _quote(text: str) -> str:
    import shlex  # noqa: PLC0415

    return shlex.quote(text)


def require_vendor() -> None:
    """Fail in CI, skip elsewhere, when the vendored ROS 2 sources are not beside the clone."""
    if ROS2_JAZZY.is_dir():
        return
    why = f"no vendored ROS 2 jazzy sources at {ROS2_JAZZY} (set MECANUM_VENDOR_DIR)"
    if os.environ.get("CI"):
        pytest.fail(why)
    pytest.skip(why)


def _pip(venv: Path, *args: str) -> None:
    done = subprocess.run(
        [str(venv / "bin" / "python"), "-m", "pip", "install", "-q", *args],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, f"pip install {' '.join(args)} failed:\n{done.stderr[-3000:]}"


def _generate_composition_interfaces(python: Path, site: Path, env: dict[str, str]) -> None:
    code = (
        "import pathlib, sys\n"
        "from rosidl_generator_py.cli import GeneratePython\n"
        "files = sorted(str(p.relative_to(sys.argv[1])) for p in pathlib.Path(sys.argv[1])"
        ".glob('srv/*.srv'))\n"
        "GeneratePython('py', typesupport_implementations=[]).generate("
        "'composition_interfaces', files, [], pathlib.Path(sys.argv[2]))\n"
    )
    out = site / "composition_interfaces"
    done = subprocess.run(
        [str(python), "-c", code, str(COMPOSITION), str(out)],
        cwd=COMPOSITION,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, f"rosidl_generator_py failed:\n{done.stderr[-3000:]}"
    shutil.rmtree(out / "tmp", ignore_errors=True)  # the intermediate .idl files
    (out / "__init__.py").write_text("")


def build_ros_tools(base: Path) -> RosTools:
    """Create the tools venv under ``base`` (about 20 s with a warm pip cache)."""
    require_vendor()
    venv = base / "ros-tools"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    site = Path(
        subprocess.run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    # The test interpreter's packages (rclpy, messages, numpy, mujoco...), not its .pth files:
    # the suite's editable install must not leak into the tools venv.
    (site / "zz_test_interpreter.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _pip(venv, *COLCON_PACKAGES)
    _pip(venv, "--no-deps", *(str(ROS2_JAZZY / d) for d in VENDORED))
    env = {
        **os.environ,
        "PATH": f"{venv / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}",
        "AMENT_PREFIX_PATH": sys.prefix,
        "PYTHONUNBUFFERED": "1",
        # Tests run from a workspace's copy (colcon test) still find the vendored references.
        "MECANUM_VENDOR_DIR": str(VENDOR),
    }
    env.pop("PYTHONPATH", None)
    env.pop("COLCON_PREFIX_PATH", None)
    _generate_composition_interfaces(python, site, env)
    return RosTools(venv=venv, env=env)


def clean_copy(destination: Path) -> Path:
    """Copy the repository's tracked files (``git ls-files``: a clean clone) to ``destination``."""
    files = subprocess.run(
        ["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True
    ).stdout.split(b"\0")
    for name in filter(None, files):
        source = REPO / name.decode()
        if not source.is_file():  # deleted in the work tree, not yet committed
            continue
        target = destination / name.decode()
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source, target)
    return destination
