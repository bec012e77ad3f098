"""The robot's geometry (R, lx, ly) read from its URDF: the suite's one source of truth.

Reads the four wheel joints ``wheel_{fl,fr,rl,rr}_joint`` (placement and axis) and the collision
geometry of each wheel's rollers. Accepts a ``.urdf`` file, a ``.xacro`` file (expanded with the
``xacro`` package) or URDF XML text. Plain ``xml.etree``: no yourdfpy needed to read three numbers.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from mecanum_description.urdf import urdf_text
from mecanum_kinematics.errors import GeometryError
from mecanum_kinematics.geometry import WHEEL_NAMES, MecanumGeometry

WHEEL_JOINT_NAMES: tuple[str, str, str, str] = tuple(  # type: ignore[assignment]
    f"wheel_{w}_joint" for w in WHEEL_NAMES
)
"""URDF names of the wheel joints, in the suite's wheel order FL, FR, RL, RR."""

# Expected signs of each wheel joint's (x, y) in the base frame, in WHEEL_NAMES order.
_PLACEMENT_SIGNS = ((1, 1), (1, -1), (-1, 1), (-1, -1))
_TOLERANCE_M = 1e-6


def _vector(element: ET.Element | None, attribute: str, default: str) -> np.ndarray:
    text = default if element is None else element.get(attribute, default)
    values = [float(v) for v in text.split()]
    if len(values) != 3:
        msg = f"expected 3 numbers in {attribute}={text!r}"
        raise GeometryError(msg)
    return np.array(values)


def _collision_radius(link: ET.Element) -> float | None:
    """Largest radius of a link's cylinder or sphere collision geometry, if it has one."""
    radii = [
        float(shape.get("radius", "nan"))
        for shape in link.findall("collision/geometry/*")
        if shape.tag in ("cylinder", "sphere")
    ]
    return max(radii) if radii else None


def _wheel_radius(wheel_link: str, links: dict[str, ET.Element], joints: list[ET.Element]) -> float:
    """Outer radius of a wheel: its rollers' envelope, else its own collision cylinder/sphere.

    A roller's reach is the distance of its joint from the wheel axis (y) plus the radius of its
    collision geometry: the radius at which a roller's middle touches the floor.
    """
    reaches = []
    for joint in joints:
        parent = joint.find("parent")
        child = joint.find("child")
        if parent is None or child is None or parent.get("link") != wheel_link:
            continue
        radius = _collision_radius(links.get(child.get("link", ""), ET.Element("link")))
        if radius is None:
            continue
        x, _, z = _vector(joint.find("origin"), "xyz", "0 0 0")
        reaches.append(math.hypot(x, z) + radius)
    if reaches:
        return max(reaches)
    own = _collision_radius(links[wheel_link])
    if own is None:
        msg = f"wheel link '{wheel_link}' has no roller and no cylinder/sphere collision geometry"
        raise GeometryError(msg)
    return own


def geometry_from_urdf(urdf: str | Path) -> MecanumGeometry:
    """Wheel radius, half wheelbase and half track of the robot a URDF describes.

    Args:
        urdf: Path to a ``.urdf`` or ``.xacro`` file (default xacro arguments), or URDF XML text.

    Returns:
        The geometry; ``lx`` and ``ly`` are the wheel joints' ``|x|`` and ``|y|``.

    Raises:
        GeometryError: The URDF cannot be read or parsed, a wheel joint is missing, misplaced
            (e.g. FL not at +x +y), has an axis other than +y (a positive speed must roll the
            robot forward), or the four wheels are not of one radius and symmetric.
    """
    where = "URDF text" if isinstance(urdf, str) and urdf.lstrip().startswith("<") else str(urdf)
    text = urdf_text(urdf)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        msg = f"{where}: not valid URDF XML: {err}"
        raise GeometryError(msg) from err
    links = {link.get("name", ""): link for link in root.findall("link")}
    joints = root.findall("joint")
    by_name = {joint.get("name", ""): joint for joint in joints}
    placements = []
    radii = []
    try:
        for name, (sx, sy) in zip(WHEEL_JOINT_NAMES, _PLACEMENT_SIGNS, strict=True):
            joint = by_name.get(name)
            if joint is None:
                msg = f"{where}: wheel joint '{name}' not found"
                raise GeometryError(msg)
            x, y, _ = _vector(joint.find("origin"), "xyz", "0 0 0")
            if not (x * sx > 0.0 or abs(x) < _TOLERANCE_M) or not y * sy > 0.0:
                msg = f"{where}: '{name}' is at x={x:g}, y={y:g}: not on its corner of the robot"
                raise GeometryError(msg)
            axis = _vector(joint.find("axis"), "xyz", "1 0 0")
            if not np.allclose(axis / np.linalg.norm(axis), (0.0, 1.0, 0.0), atol=1e-9):
                msg = f"{where}: '{name}' has axis {axis.tolist()}, expected [0, 1, 0] (+y)"
                raise GeometryError(msg)
            child = joint.find("child")
            wheel_link = "" if child is None else child.get("link", "")
            if wheel_link not in links:
                msg = f"{where}: '{name}' has no child link"
                raise GeometryError(msg)
            placements.append((abs(x), abs(y)))
            radii.append(_wheel_radius(wheel_link, links, joints))
    except ValueError as err:
        if isinstance(err, GeometryError):
            raise
        msg = f"{where}: bad number in a wheel joint or its collision geometry: {err}"
        raise GeometryError(msg) from err
    spread = np.ptp(np.array(placements), axis=0)
    if np.any(spread > _TOLERANCE_M) or np.ptp(radii) > _TOLERANCE_M:
        msg = f"{where}: wheels not symmetric: |x|,|y| = {placements}, radii = {radii}"
        raise GeometryError(msg)
    lx, ly = np.mean(np.array(placements), axis=0)
    return MecanumGeometry(wheel_radius=float(np.mean(radii)), lx=float(lx), ly=float(ly))
