"""The colcon/ament install layout of the suite (standard library only: setup.py imports it).

One ``pyproject.toml`` installs six Python packages. colcon sees them as one ``ament_python``
package, ``mecanum`` (the root ``package.xml``), whose ``setup.py`` adds to the usual install:

* an ament index marker per ROS package name (``mecanum`` and each of the five Python
  packages): ``share/ament_index/resource_index/packages/<name>``, so ``ros2 run``,
  ``ros2 launch`` and ``ament_index_python`` find ``mecanum_sim`` etc. in the install prefix;
* a launcher per console script under ``lib/<package>/<script>``, where ``<package>`` is the
  Python package of the script's entry point (``mecanum_sim = mecanum_sim.sim_node:main`` gives
  ``lib/mecanum_sim/mecanum_sim``): where ``ros2 run <package> <executable>`` looks;
* ``package.xml`` in ``share/mecanum``, and the launch files, robot YAML and xacro of
  ``mecanum_bringup`` in ``share/mecanum_bringup/``.

The launchers are generated from ``[project.scripts]``, so they cannot drift from the console
scripts. See docs/ros.md.
"""

from __future__ import annotations

import re
from pathlib import Path

ROS_PACKAGE = "mecanum"
PYTHON_PACKAGES = (
    "mecanum_description",
    "mecanum_kinematics",
    "mecanum_sim",
    "mecanum_trajectory",
    "mecanum_hw",
    "mecanum_bringup",
)
INDEX_DIR = "share/ament_index/resource_index/packages"

_LAUNCHER = """#!/usr/bin/env python3
# ros2 run launcher, generated from pyproject.toml [project.scripts]: {name} = {target}
import sys

from {module} import {function}

sys.exit({function}())
"""


def console_scripts(pyproject: Path) -> dict[str, str]:
    """``[project.scripts]`` of a pyproject file: script name -> ``module:function``."""
    text = pyproject.read_text(encoding="utf-8")
    try:
        import tomllib  # noqa: PLC0415 (Python >= 3.11)
    except ModuleNotFoundError:  # pragma: no cover (Python 3.10: a plain parse of one table)
        return _parse_scripts_table(text)
    scripts = tomllib.loads(text).get("project", {}).get("scripts", {})
    return {str(k): str(v) for k, v in scripts.items()}


def _parse_scripts_table(text: str) -> dict[str, str]:
    match = re.search(r"^\[project\.scripts\]\s*$(.*?)(?=^\[|\Z)", text, re.M | re.S)
    body = match.group(1) if match else ""
    pairs = re.findall(r'^\s*"?([\w.-]+)"?\s*=\s*"([^"]+)"', body, re.M)
    return dict(pairs)


def launcher_text(name: str, target: str) -> str:
    """The ``lib/<package>/<name>`` launcher of console script ``name = target``."""
    module, _, function = target.partition(":")
    return _LAUNCHER.format(name=name, target=target, module=module, function=function or "main")


def script_package(target: str) -> str:
    """The ROS package a console script belongs to: the top Python package of its module."""
    return target.split(":", 1)[0].split(".", 1)[0]


def data_files(root: Path, generated: Path) -> list[tuple[str, list[str]]]:
    """``setup(data_files=...)`` for the ament layout; writes the generated files.

    Args:
        root: The repository root (where ``pyproject.toml`` and ``package.xml`` are).
        generated: Directory for the generated markers and launchers (created). Relative paths
            are relative to ``root``, as setuptools wants.

    Returns:
        ``(install directory relative to the prefix, [source files])`` pairs; the sources are
        relative to ``root`` when ``generated`` is.
    """
    out = generated if generated.is_absolute() else root / generated

    def rel(path: Path) -> str:
        return str(path.relative_to(root)) if not generated.is_absolute() else str(path)

    index = out / "index"
    index.mkdir(parents=True, exist_ok=True)
    markers = []
    for name in (ROS_PACKAGE, *PYTHON_PACKAGES):
        marker = index / name
        marker.write_text("")
        markers.append(rel(marker))
    files: list[tuple[str, list[str]]] = [
        (INDEX_DIR, markers),
        (f"share/{ROS_PACKAGE}", ["package.xml"]),
    ]
    by_package: dict[str, list[str]] = {}
    for name, target in sorted(console_scripts(root / "pyproject.toml").items()):
        package = script_package(target)
        launcher = out / "lib" / package / name
        launcher.parent.mkdir(parents=True, exist_ok=True)
        launcher.write_text(launcher_text(name, target))
        launcher.chmod(0o755)
        by_package.setdefault(package, []).append(rel(launcher))
    files.extend((f"lib/{package}", paths) for package, paths in sorted(by_package.items()))
    shared = (
        ("mecanum_bringup", "launch", "*.launch.py"),
        ("mecanum_description", "config", "*.yaml"),
        ("mecanum_description", "urdf", "*.xacro"),
    )
    for package, sub, pattern in shared:
        paths = sorted(p for p in (root / package / sub).glob(pattern) if p.is_file())
        if paths:
            files.append((f"share/{package}/{sub}", [str(p.relative_to(root)) for p in paths]))
    return files
