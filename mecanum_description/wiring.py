"""How a robot is wired and assembled: which wheel each servo drives, its sense, the rollers.

Pure (no rclpy, no MuJoCo). Indexed in *servo order*: the order in which the configuration
addresses the wheels (FL FR RL RR). ``servo_to_wheel = ("FL", "RL", "FR", "RR")`` means the
servo configured as FR actually drives the rear-left wheel; ``wheel_sign[i] = -1`` means servo
``i`` turns its wheel the other way round; ``roller_layout = "O"`` means the wheels were swapped
left-right on assembly (rollers mirrored).

A plant robot YAML may carry a ``wiring:`` section (read by :func:`load_wiring`): the simulated
robot is then built that way while the controller believes the nominal robot.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from mecanum_description.errors import RobotConfigError
from mecanum_description.robot import DEFAULT_ROBOT_CONFIG

WHEELS: tuple[str, str, str, str] = ("FL", "FR", "RL", "RR")
"""Wheel positions in the configuration's order."""

LAYOUTS = ("X", "O")


class WiringError(RobotConfigError):
    """A ``wiring:`` section or a wiring value is malformed."""


@dataclass(frozen=True)
class Wiring:
    """One way the robot is wired and assembled (see the module doc)."""

    servo_to_wheel: tuple[str, str, str, str] = WHEELS
    wheel_sign: tuple[int, int, int, int] = (1, 1, 1, 1)
    roller_layout: str = "X"

    def __post_init__(self) -> None:
        s2w = tuple(self.servo_to_wheel)
        if len(s2w) != 4 or sorted(s2w) != sorted(WHEELS):
            msg = f"servo_to_wheel must name each of {list(WHEELS)} once, got {list(s2w)}"
            raise WiringError(msg)
        if len(self.wheel_sign) != 4 or any(s not in (1, -1) for s in self.wheel_sign):
            msg = f"wheel_sign must be 4 values of 1 or -1, got {list(self.wheel_sign)}"
            raise WiringError(msg)
        if self.roller_layout not in LAYOUTS:
            msg = f"roller_layout must be 'X' or 'O', got {self.roller_layout!r}"
            raise WiringError(msg)

    @property
    def is_nominal(self) -> bool:
        """True when wired and assembled as configured."""
        return self == Wiring()

    @property
    def wheel_index(self) -> tuple[int, int, int, int]:
        """Index (FL FR RL RR = 0..3) of the wheel each servo drives, in servo order."""
        i = [WHEELS.index(w) for w in self.servo_to_wheel]
        return (i[0], i[1], i[2], i[3])

    def equivalent(self) -> Wiring:
        """The member of this wiring's symmetry class with the other roller layout.

        With the IMU at the centre, O rollers look to the encoders and the IMU exactly like X
        rollers with the front and rear servos swapped (FL<->RL, FR<->RR): both have the same
        twist for each servo alone.
        """
        swap = {"FL": "RL", "RL": "FL", "FR": "RR", "RR": "FR"}
        s = tuple(swap[w] for w in self.servo_to_wheel)
        return Wiring(
            (s[0], s[1], s[2], s[3]), self.wheel_sign, "O" if self.roller_layout == "X" else "X"
        )

    def same_class(self, other: Wiring) -> bool:
        """True when ``other`` cannot be told from this wiring by encoders and IMU."""
        return other in (self, self.equivalent())

    @property
    def changes(self) -> int:
        """Number of differences from the configuration: moved servos, reversed ones, layout."""
        moved = sum(1 for s, w in zip(self.servo_to_wheel, WHEELS, strict=True) if s != w)
        reversed_ = sum(1 for s in self.wheel_sign if s < 0)
        return moved + reversed_ + (1 if self.roller_layout != "X" else 0)

    def to_dict(self) -> dict[str, Any]:
        """The YAML / JSON form."""
        return {
            "servo_to_wheel": list(self.servo_to_wheel),
            "wheel_sign": list(self.wheel_sign),
            "roller_layout": self.roller_layout,
        }


def wiring_from_mapping(data: Mapping[str, Any], where: str = "wiring") -> Wiring:
    """A :class:`Wiring` from a ``wiring:`` mapping (missing keys: as configured).

    Raises:
        WiringError: Unknown key or a bad value.
    """
    if not isinstance(data, Mapping):
        msg = f"{where}: must be a mapping, got {type(data).__name__}"
        raise WiringError(msg)
    unknown = set(data) - {"servo_to_wheel", "wheel_sign", "roller_layout"}
    if unknown:
        msg = f"{where}: unknown key(s) {sorted(unknown)}"
        raise WiringError(msg)
    s2w: Sequence[Any] = data.get("servo_to_wheel", WHEELS)
    signs: Sequence[Any] = data.get("wheel_sign", (1, 1, 1, 1))
    if not isinstance(s2w, Sequence) or isinstance(s2w, str) or len(s2w) != 4:
        msg = f"{where}.servo_to_wheel: must be a list of 4 wheel names, got {s2w!r}"
        raise WiringError(msg)
    if not isinstance(signs, Sequence) or isinstance(signs, str) or len(signs) != 4:
        msg = f"{where}.wheel_sign: must be a list of 4 values of 1 or -1, got {signs!r}"
        raise WiringError(msg)
    if any(isinstance(s, bool) or not isinstance(s, int) for s in signs):
        msg = f"{where}.wheel_sign: must be a list of 4 values of 1 or -1, got {list(signs)!r}"
        raise WiringError(msg)
    names = tuple(str(w).upper() for w in s2w)
    try:
        return Wiring(
            (names[0], names[1], names[2], names[3]),
            (int(signs[0]), int(signs[1]), int(signs[2]), int(signs[3])),
            str(data.get("roller_layout", "X")).upper(),
        )
    except WiringError as err:
        raise WiringError(f"{where}: {err}") from err


def load_wiring(config_file: str | Path | None) -> Wiring:
    """The ``wiring:`` section of a robot YAML (none: as configured).

    Raises:
        WiringError: The file does not parse or its section is malformed.
    """
    path = Path(config_file) if config_file is not None else DEFAULT_ROBOT_CONFIG
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as err:
        msg = f"cannot read {path}: {err}"
        raise WiringError(msg) from err
    if not isinstance(data, Mapping) or data.get("wiring") is None:
        return Wiring()
    return wiring_from_mapping(data["wiring"], where=f"{path}: wiring")


__all__ = ["LAYOUTS", "WHEELS", "Wiring", "WiringError", "load_wiring", "wiring_from_mapping"]
