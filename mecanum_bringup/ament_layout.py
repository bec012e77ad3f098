"""The colcon/ament install layout of the suite (standard library only: setup.py imports it).

One ``pyproject.toml`` installs six Python packages. colcon sees them as one ``ament_python``
package, ``mecanum`` (the root ``package.xml``), whose ``setup.py`` adds to the usual install:

* an ament index marker per ROS package name (``mecanum`` and each of the five Python
  packages): ``share/ament_index/resource_index/packages/<name>``, so ``ros2 run``,
  ``ros2 launch`` and ``ament_index_python`` find ``mecanum_sim`` etc. in the install prefix;
* a launcher per console script under ``lib/<package>/<script>``, where ``<package>`` is the
  Python package of the script's entry point (``mecanum_sim = mecanum_sim.sim_node:main`` gives
  ``lib/mecanum_sim/mecanum_sim``): where ``ros2 run <package> <executable>`` looks;
* ``package.xml`` in ``share/mecanum``, and a manifest per Python package in
  ``share/<package>/package.xml`` (so ``ros2 pkg xml mecanum_sim`` and
  ``get_package_share_directory('mecanum_sim')`` work): the root manifest with the package's
  name and the first line of its docstring as description (the dependencies are those of the
  one distribution that installs them all);
* the launch files, robot YAML and xacro of ``mecanum_bringup`` in ``share/mecanum_bringup/``.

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


def package_manifest(root_manifest: str, package: str, description: str) -> str:
    """The ``share/<package>/package.xml`` of one Python package, from the root manifest.

    Args:
        root_manifest: The text of the repository's ``package.xml`` (package ``mecanum``).
        package: The Python package (ROS package name).
        description: One line saying what the package holds.

    Returns:
        The root manifest with ``<name>`` and ``<description>`` replaced.

    Raises:
        ValueError: The root manifest has no ``<name>`` or ``<description>`` element.
    """
    text, names = re.subn(r"<name>[^<]*</name>", f"<name>{package}</name>", root_manifest, count=1)
    text, descriptions = re.subn(
        r"<description>.*?</description>",
        f"<description>{_xml_escape(description)}</description>",
        text,
        count=1,
        flags=re.S,
    )
    if not (names and descriptions):
        raise ValueError("package.xml needs a <name> and a <description> element")
    note = f"<!-- Generated from the root package.xml (package {ROS_PACKAGE}) for {package}. -->"
    return text.replace("<package format=", f"{note}\n<package format=", 1)


def _xml_escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def package_description(package_dir: Path) -> str:
    """The first line of a Python package's docstring (its ``__init__.py``), or its name."""
    import ast  # noqa: PLC0415

    init = package_dir / "__init__.py"
    doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))) if init.is_file() else None
    return doc.strip().splitlines()[0] if doc else package_dir.name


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

    out.mkdir(parents=True, exist_ok=True)
    # The generated manifests are named package.xml (setuptools installs a file under its own
    # name): keep colcon and rosdep from taking them for packages of the source tree.
    for ignore in ("COLCON_IGNORE", "AMENT_IGNORE", "CATKIN_IGNORE"):
        (out / ignore).write_text("")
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
    root_manifest = (root / "package.xml").read_text(encoding="utf-8")
    for package in PYTHON_PACKAGES:
        manifest = out / "share" / package / "package.xml"
        manifest.parent.mkdir(parents=True, exist_ok=True)
        manifest.write_text(
            package_manifest(root_manifest, package, package_description(root / package))
        )
        files.append((f"share/{package}", [rel(manifest)]))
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
