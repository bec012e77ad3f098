"""Every declared parameter of every node, given a bad value, stops the node from starting.

Table-driven: the bad values are derived from each node's own ``ParamSpec`` table (below its
minimum, above its maximum, not finite, of the wrong type, a string outside its choices, a list of
the wrong length), each node is built in-process with that one override, and the test asserts a
``ParameterError`` whose message names the parameter. Then each console script is started once
with a bad ``--ros-args -p`` value: one line ``error: ...`` on stderr, exit status 1, no traceback.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

import pytest

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")

from helpers.figures import report
from helpers.ros import ros_harness
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from mecanum_bringup.recorder import RECORDER_PARAMS
from mecanum_bringup.recorder_node import RecorderNode
from mecanum_hw.driver import HW_PARAMS
from mecanum_hw.hw_node import MecanumHwNode
from mecanum_kinematics.drive import DRIVE_PARAMS
from mecanum_kinematics.drive_node import MecanumDriveNode
from mecanum_kinematics.errors import ParameterError
from mecanum_kinematics.params import ParamSpec
from mecanum_sim.sim_node import MecanumSimNode
from mecanum_sim.stepper import SIM_PARAMS
from mecanum_trajectory.tracker import TRACKER_PARAMS
from mecanum_trajectory.tracker_node import TrajectoryTrackerNode

BIN = Path(sys.executable).parent


class NodeUnderTest(NamedTuple):
    script: str
    specs: tuple[ParamSpec, ...]
    factory: Callable[..., Node]


NODES = (
    NodeUnderTest("mecanum_drive", DRIVE_PARAMS, MecanumDriveNode),
    NodeUnderTest("mecanum_sim", SIM_PARAMS, MecanumSimNode),
    NodeUnderTest("trajectory_tracker", TRACKER_PARAMS, TrajectoryTrackerNode),
    NodeUnderTest("mecanum_hw", HW_PARAMS, MecanumHwNode),
    NodeUnderTest("mecanum_record", RECORDER_PARAMS, RecorderNode),
)


def is_number(spec: ParamSpec) -> bool:
    return isinstance(spec.default, (int, float)) and not isinstance(spec.default, bool)


def bad_values(spec: ParamSpec) -> Iterator[tuple[str, object]]:
    """(why, value) pairs that the spec must refuse."""
    default = spec.default
    if isinstance(default, bool):
        yield "a string for a bool", "yes"
        yield "an integer for a bool", 1
        return
    if is_number(spec):
        assert spec.min_value is not None and spec.max_value is not None
        low, high = spec.min_value, spec.max_value
        width = high - low
        if isinstance(default, int):
            yield "below the minimum", int(low) - 1
            yield "above the maximum", int(high) + 1
            yield "a float for an integer", float(default) + 0.5
        else:
            yield "below the minimum", low - max(1.0, width)
            yield "above the maximum", high + max(1.0, width)
            yield "NaN", math.nan
            yield "infinity", math.inf
            yield "1e308", 1e308 if high < 1e308 else -1e308
        yield "a string for a number", "fast"
        yield "a bool for a number", True
        return
    if isinstance(default, str):
        yield "a number for a string", 3.5
        if spec.choices is not None:
            yield "not one of the choices", "no_such_choice"
        return
    yield "a number for a list", 2.0
    if spec.length is not None:
        yield "a list of the wrong length", ["a"] * (spec.length + 1)


CASES = [
    (node, spec, why, value)
    for node in NODES
    for spec in node.specs
    for why, value in bad_values(spec)
]


def test_every_numeric_parameter_has_a_finite_range() -> None:
    unbounded = [
        f"{node.script}.{spec.name}"
        for node in NODES
        for spec in node.specs
        if is_number(spec) and (spec.min_value is None or spec.max_value is None)
    ]
    assert not unbounded, f"numeric parameters without a range: {unbounded}"


def _refusal(context: Context, node: NodeUnderTest, spec: ParamSpec, value: object) -> str | None:
    """None when the node refused to start naming the parameter, else what happened instead."""
    override = [Parameter(spec.name, value=value)]
    try:
        started = node.factory(context=context, parameter_overrides=override)
    except ParameterError as err:
        if re.search(rf"\b{re.escape(spec.name)}\b", str(err)):
            return None
        return f"ParameterError not naming it: {err}"
    except Exception as err:  # the finding is any other exception
        return f"{type(err).__name__}: {err}"
    started.destroy_node()
    return "started"


def test_every_bad_parameter_value_refuses_to_start_naming_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # a recorder that wrongly started would create its bag here
    failures: list[str] = []
    with ros_harness() as h:
        for node, spec, why, value in CASES:
            outcome = _refusal(h.context, node, spec, value)
            if outcome is not None:
                failures.append(f"{node.script} {spec.name}={value!r} ({why}): {outcome}")
    rejected = len(CASES) - len(failures)
    params = sum(len(n.specs) for n in NODES)
    report("bad parameters rejected", f"{rejected}/{len(CASES)} ({params} parameters, 5 nodes)")
    assert not failures, "\n".join(failures)


def test_each_node_starts_with_its_defaults(tmp_path: Path) -> None:
    """The refusals above are about the bad value: the same nodes start with good ones."""
    with ros_harness() as h:
        for node in NODES:
            kwargs: dict[str, Any] = {"context": h.context}
            if node.specs is RECORDER_PARAMS:
                kwargs["parameter_overrides"] = [Parameter("output", value=str(tmp_path / "b"))]
            node.factory(**kwargs).destroy_node()


SCRIPT_CASES = [
    ("mecanum_drive", "wheel_radius", "-0.04"),
    ("mecanum_sim", "publish_rate", "fast"),
    ("trajectory_tracker", "laps", "0"),
    ("mecanum_hw", "baud_rate", "1.5"),
    ("mecanum_record", "poll_period_s", "100.0"),
]


@pytest.mark.parametrize(("script", "name", "value"), SCRIPT_CASES)
def test_console_script_with_a_bad_parameter_prints_one_line_and_exits_1(
    script: str, name: str, value: str, tmp_path: Path
) -> None:
    done = subprocess.run(
        [str(BIN / script), "--ros-args", "-p", f"{name}:={value}"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
        check=False,
    )
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("error: ")
    assert f"'{name}'" in lines[0]
    assert not any(tmp_path.iterdir()), "the refused node left files behind"
