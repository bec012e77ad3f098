"""geometry_from_urdf: the controller reads R, lx, ly from the simulator's description."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from mecanum_description.errors import UrdfError
from mecanum_description.robot import DEFAULT_ROBOT_CONFIG, DEFAULT_XACRO, load_robot_config
from mecanum_description.urdf import urdf_text
from mecanum_kinematics import GeometryError, MecanumGeometry
from mecanum_kinematics.urdf import geometry_from_urdf


def _wheel(name: str, x: float, y: float, axis: str = "0 1 0", radius: float = 0.05) -> str:
    return f"""
  <link name="{name}_link"><collision><geometry><cylinder radius="{radius}" length="0.02"/>
  </geometry></collision></link>
  <joint name="wheel_{name}_joint" type="continuous"><parent link="base_link"/>
  <child link="{name}_link"/><origin xyz="{x} {y} 0"/><axis xyz="{axis}"/></joint>"""


def _robot(*wheels: str) -> str:
    return '<robot name="r"><link name="base_link"/>' + "".join(wheels) + "</robot>"


SIMPLE = _robot(
    _wheel("fl", 0.2, 0.15),
    _wheel("fr", 0.2, -0.15),
    _wheel("rl", -0.2, 0.15),
    _wheel("rr", -0.2, -0.15),
)


def test_default_xacro_gives_exactly_what_robot_yaml_says() -> None:
    config = load_robot_config()
    geometry = geometry_from_urdf(DEFAULT_XACRO)
    assert geometry.wheel_radius == pytest.approx(config.wheel.radius_m, abs=1e-12)
    assert geometry.lx == pytest.approx(config.chassis.lx_m, abs=1e-12)
    assert geometry.ly == pytest.approx(config.chassis.ly_m, abs=1e-12)


def test_urdf_file_xacro_file_and_text_agree(tmp_path: Path) -> None:
    text = urdf_text(DEFAULT_XACRO)
    path = tmp_path / "robot.urdf"
    path.write_text(text, encoding="utf-8")
    assert geometry_from_urdf(path) == geometry_from_urdf(text)
    assert geometry_from_urdf(str(DEFAULT_XACRO)) == geometry_from_urdf(text)


def test_xacro_follows_its_config_file_argument(tmp_path: Path) -> None:
    data = yaml.safe_load(DEFAULT_ROBOT_CONFIG.read_text(encoding="utf-8"))
    data["wheel"]["radius_m"] = 0.05
    data["chassis"]["lx_m"] = 0.15
    data["rollers"]["count"] = 8
    config = tmp_path / "big.yaml"
    config.write_text(yaml.safe_dump(data), encoding="utf-8")
    text = urdf_text(DEFAULT_XACRO, xacro_args={"config_file": str(config)})
    geometry = geometry_from_urdf(text)
    assert (geometry.wheel_radius, geometry.lx, geometry.ly) == pytest.approx((0.05, 0.15, 0.12))
    assert text.count("roller_fl_") == 8 * 4  # link, joint, collision names and child refs


def test_urdf_names_follow_rep105_and_load_in_yourdfpy(tmp_path: Path) -> None:
    yourdfpy = pytest.importorskip("yourdfpy")
    path = tmp_path / "robot.urdf"
    path.write_text(urdf_text(DEFAULT_XACRO), encoding="utf-8")
    robot = yourdfpy.URDF.load(str(path))
    joints = robot.robot.joints
    names = {j.name for j in joints}
    assert {"wheel_fl_joint", "wheel_fr_joint", "wheel_rl_joint", "wheel_rr_joint"} <= names
    assert {"base_link", "imu_link"} <= {link.name for link in robot.robot.links}
    rollers = [j for j in joints if j.name.startswith("roller_")]
    assert len(rollers) == 4 * load_robot_config().rollers.count
    assert all(j.type == "continuous" for j in rollers)


def test_wheel_without_rollers_uses_its_own_collision_cylinder() -> None:
    assert geometry_from_urdf(SIMPLE) == MecanumGeometry(0.05, 0.2, 0.15)


@pytest.mark.parametrize(
    ("urdf", "match"),
    [
        (_robot(_wheel("fl", 0.2, 0.15)), "'wheel_fr_joint' not found"),
        (
            _robot(
                _wheel("fl", 0.2, -0.15),
                _wheel("fr", 0.2, 0.15),
                _wheel("rl", -0.2, 0.15),
                _wheel("rr", -0.2, -0.15),
            ),
            "not on its corner",
        ),
        (
            _robot(
                _wheel("fl", 0.2, 0.15, axis="0 -1 0"),
                _wheel("fr", 0.2, -0.15),
                _wheel("rl", -0.2, 0.15),
                _wheel("rr", -0.2, -0.15),
            ),
            "expected \\[0, 1, 0\\]",
        ),
        (
            _robot(
                _wheel("fl", 0.2, 0.15),
                _wheel("fr", 0.2, -0.15),
                _wheel("rl", -0.2, 0.15),
                _wheel("rr", -0.25, -0.15),
            ),
            "not symmetric",
        ),
        (
            _robot(
                _wheel("fl", 0.2, 0.15, radius=0.06),
                _wheel("fr", 0.2, -0.15),
                _wheel("rl", -0.2, 0.15),
                _wheel("rr", -0.2, -0.15),
            ),
            "not symmetric",
        ),
        ("<robot><link", "not valid URDF XML"),
    ],
)
def test_bad_descriptions_give_clear_errors(urdf: str, match: str) -> None:
    with pytest.raises(GeometryError, match=match):
        geometry_from_urdf(urdf)


def test_missing_files_give_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(UrdfError, match="cannot read URDF"):
        geometry_from_urdf(tmp_path / "nope.urdf")
    with pytest.raises(UrdfError, match="cannot expand xacro"):
        geometry_from_urdf(tmp_path / "nope.urdf.xacro")
