"""URDF text from the robot description: a ``.urdf`` file, a ``.xacro`` file or XML text."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from xml.parsers.expat import ExpatError

from mecanum_description.errors import UrdfError
from mecanum_description.robot import DEFAULT_XACRO, RobotConfig


def urdf_text(urdf: str | Path, *, xacro_args: Mapping[str, str] | None = None) -> str:
    """URDF XML from a path (``.urdf`` or ``.xacro``) or from XML text.

    Args:
        urdf: A file path, or XML text (anything starting with ``<`` after whitespace).
        xacro_args: ``name: value`` arguments for a xacro file (e.g. ``config_file``).

    Returns:
        The URDF as XML text.

    Raises:
        UrdfError: The file cannot be read or the xacro fails to expand.
    """
    if isinstance(urdf, str) and urdf.lstrip().startswith("<"):
        return urdf
    path = Path(urdf)
    if path.suffix == ".xacro":
        import xacro  # noqa: PLC0415 (only xacro files need it)

        try:
            doc = xacro.process_file(str(path), mappings=dict(xacro_args or {}))
        except (OSError, ValueError, ExpatError, xacro.XacroException) as err:
            msg = f"cannot expand xacro {path}: {err}"
            raise UrdfError(msg) from err
        text: str = doc.toprettyxml(indent="  ")
        return text
    try:
        return path.read_text(encoding="utf-8")
    except OSError as err:
        msg = f"cannot read URDF {path}: {err}"
        raise UrdfError(msg) from err


def robot_urdf(robot: RobotConfig, *, xacro_file: str | Path = DEFAULT_XACRO) -> str:
    """The URDF of one robot YAML: the xacro expanded with ``config_file`` set to its file.

    Raises:
        UrdfError: The xacro fails to expand.
    """
    return urdf_text(xacro_file, xacro_args={"config_file": str(robot.path.resolve())})
