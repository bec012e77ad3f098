"""The ``wiring:`` section of a plant robot YAML and the Wiring value."""

from __future__ import annotations

from pathlib import Path

import pytest

from mecanum_description.robot import DEFAULT_ROBOT_CONFIG
from mecanum_description.wiring import Wiring, WiringError, load_wiring, wiring_from_mapping


def test_no_section_is_as_configured() -> None:
    assert load_wiring(DEFAULT_ROBOT_CONFIG) == Wiring()
    assert Wiring().is_nominal


def test_section_read_in_servo_order(tmp_path: Path) -> None:
    plant = tmp_path / "plant.yaml"
    plant.write_text(
        DEFAULT_ROBOT_CONFIG.read_text(encoding="utf-8")
        + "\nwiring:\n  servo_to_wheel: [FL, RL, FR, RR]\n  wheel_sign: [1, -1, 1, 1]\n"
        "  roller_layout: O\n",
        encoding="utf-8",
    )
    w = load_wiring(plant)
    assert w.servo_to_wheel == ("FL", "RL", "FR", "RR")
    assert w.wheel_sign == (1, -1, 1, 1)
    assert w.roller_layout == "O"
    assert w.wheel_index == (0, 2, 1, 3)
    assert w.changes == 4  # two moved servos, one reversed, the rollers


@pytest.mark.parametrize(
    ("section", "words"),
    [
        ({"servo_to_wheel": ["FL", "FL", "RL", "RR"]}, "each of"),
        ({"servo_to_wheel": ["FL", "FR", "RL"]}, "list of 4"),
        ({"wheel_sign": [1, 0, 1, 1]}, "values of 1 or -1"),
        ({"wheel_sign": [True, 1, 1, 1]}, "values of 1 or -1"),
        ({"roller_layout": "Y"}, "'X' or 'O'"),
        ({"servo_order": [1, 2, 3, 4]}, "unknown key"),
    ],
)
def test_bad_section_is_a_clear_error(section: dict[str, object], words: str) -> None:
    with pytest.raises(WiringError, match=words):
        wiring_from_mapping(section)


def test_symmetry_partner_swaps_front_and_rear() -> None:
    w = Wiring(("FL", "RL", "FR", "RR"), (1, -1, 1, 1), "X")
    e = w.equivalent()
    assert e == Wiring(("RL", "FL", "RR", "FR"), (1, -1, 1, 1), "O")
    assert e.equivalent() == w
    assert w.same_class(e)
