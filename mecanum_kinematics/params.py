"""Declarative node parameters: one table per node, validated in one place.

Each node lists its parameters as :class:`ParamSpec` rows. The ROS adapter
(:mod:`mecanum_kinematics.ros_params`) turns them into declared parameters with descriptors;
:func:`validate_value` gives every node the same error message for a bad value. Keeping the table
pure lets tests walk every parameter of every node without starting ROS.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Union

from mecanum_kinematics.errors import ParameterError

ParamValue = Union[bool, int, float, str, list[str], list[float]]  # noqa: UP007 (runtime alias, py3.10)


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter.

    Attributes:
        name: Parameter name as seen by ROS.
        default: Default value; its Python type is the parameter's type (int parameters also
            accept nothing but ints; float parameters accept ints too).
        description: What it is, with its unit.
        min_value: Smallest allowed value for numbers (inclusive), or None.
        max_value: Largest allowed value for numbers (inclusive), or None.
        choices: Allowed values for a string parameter, or None.
        length: Required length for a list parameter, or None.
    """

    name: str
    default: ParamValue
    description: str
    min_value: float | None = None
    max_value: float | None = None
    choices: tuple[str, ...] | None = None
    length: int | None = None

    @property
    def range_text(self) -> str:
        """Human-readable allowed range."""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if isinstance(self.default, list):
            return f"a list of {self.length} values" if self.length else "a list"
        if isinstance(self.default, bool):
            return "true or false"
        if isinstance(self.default, str):
            return "a string"
        low = "-inf" if self.min_value is None else f"{self.min_value:g}"
        high = "inf" if self.max_value is None else f"{self.max_value:g}"
        return f"a number in [{low}, {high}]"


def validate_value(spec: ParamSpec, value: object) -> ParamValue:  # noqa: PLR0912 (one branch per type)
    """Check one value against its spec.

    Args:
        spec: The parameter's spec.
        value: The value given (from YAML, an override or the command line).

    Returns:
        The value converted to the parameter's type (an int for a float parameter becomes float).

    Raises:
        ParameterError: Wrong type or out of range; the message names the parameter, the value
            and what is allowed.
    """

    def fail(why: str) -> ParameterError:
        return ParameterError(
            f"parameter '{spec.name}' = {value!r}: {why}; allowed: {spec.range_text}"
        )

    default = spec.default
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise fail("expected true or false")
        return value
    if isinstance(default, (int, float)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise fail("expected a number")
        if isinstance(default, int) and not isinstance(value, int):
            raise fail("expected an integer")
        number: float | int = value if isinstance(default, int) else float(value)
        if not math.isfinite(number):
            raise fail("must be finite")
        if spec.min_value is not None and number < spec.min_value:
            raise fail("below the minimum")
        if spec.max_value is not None and number > spec.max_value:
            raise fail("above the maximum")
        return number
    if isinstance(default, str):
        if not isinstance(value, str):
            raise fail("expected a string")
        if spec.choices is not None and value not in spec.choices:
            raise fail("not an allowed choice")
        return value
    if not isinstance(value, (list, tuple)):
        raise fail("expected a list")
    if spec.length is not None and len(value) != spec.length:
        raise fail(f"expected {spec.length} items, got {len(value)}")
    element_is_str = all(isinstance(v, str) for v in default)
    if element_is_str:
        if not all(isinstance(v, str) and v for v in value):
            raise fail("expected non-empty strings")
        return [str(v) for v in value]
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise fail("expected numbers")
    return [float(v) for v in value]


def validate_all(specs: Sequence[ParamSpec], values: Mapping[str, object]) -> dict[str, ParamValue]:
    """Validate a full set of values; missing names take their defaults.

    Raises:
        ParameterError: For the first bad value, or for a name no spec declares.
    """
    known = {s.name for s in specs}
    unknown = sorted(set(values) - known)
    if unknown:
        msg = f"unknown parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}"
        raise ParameterError(msg)
    return {s.name: validate_value(s, values.get(s.name, s.default)) for s in specs}


HELP_FLAGS = ("-h", "--help")


def wants_help(argv: Sequence[str]) -> bool:
    """Whether a node's command line asks for help (``-h``/``--help`` before ``--ros-args``).

    Args:
        argv: The command line, program name first (``sys.argv``).
    """
    own = list(argv[1:])
    if "--ros-args" in own:
        own = own[: own.index("--ros-args")]
    return any(arg in HELP_FLAGS for arg in own)


def node_help(executable: str, summary: str, specs: Sequence[ParamSpec]) -> str:
    """The usage text of a node: how to run it and every parameter with default and range.

    Args:
        executable: The console script (and ``ros2 run`` executable) name.
        summary: One paragraph on what the node does.
        specs: The node's parameter table.

    Returns:
        The text, ending with a newline.
    """
    lines = [
        f"usage: {executable} [-h] [--ros-args -p NAME:=VALUE ... --params-file FILE.yaml]",
        "",
        summary.strip(),
        "",
        "parameters (set with --ros-args -p NAME:=VALUE):",
    ]
    for spec in specs:
        default = spec.default
        shown = str(default).lower() if isinstance(default, bool) else repr(default)
        lines.append(f"  {spec.name} (default {shown}; {spec.range_text})")
        lines.append(f"      {spec.description}")
    return "\n".join(lines) + "\n"
