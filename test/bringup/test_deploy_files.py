"""The shipped udev rule and systemd unit name the board and a launch that exists."""

from __future__ import annotations

import ast
import configparser
import re
from pathlib import Path

DEPLOY = Path(__file__).resolve().parents[2] / "mecanum_bringup" / "deploy"
LAUNCH = DEPLOY.parent / "launch" / "robot.launch.py"


def test_udev_rule_names_the_opencr_for_dialout() -> None:
    rule = (DEPLOY / "99-opencr.rules").read_text(encoding="utf-8")
    line = next(x for x in rule.splitlines() if x and not x.startswith("#"))
    assert 'ATTRS{idVendor}=="0483"' in line
    assert 'ATTRS{idProduct}=="5740"' in line
    assert 'SYMLINK+="opencr"' in line
    assert 'GROUP="dialout"' in line


def test_unit_starts_the_robot_launch_with_its_real_arguments() -> None:
    unit = configparser.ConfigParser(strict=False, interpolation=None)
    unit.optionxform = str  # type: ignore[assignment,method-assign]
    unit.read(DEPLOY / "mecanum-robot.service", encoding="utf-8")
    assert unit["Unit"]["BindsTo"] == "dev-opencr.device"
    assert unit["Install"]["WantedBy"] == "multi-user.target"
    command = unit["Service"]["ExecStart"]
    assert "ros2 launch mecanum_bringup robot.launch.py" in command
    tree = ast.parse(LAUNCH.read_text(encoding="utf-8"))
    table = next(
        n.value
        for n in tree.body
        if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", "") == "ARGUMENTS"
    )
    declared = {name for name, _, _ in ast.literal_eval(table)}
    used = set(re.findall(r"(\w+):=", command))
    assert used and used <= declared, used - declared
    assert "port:=/dev/opencr" in command
