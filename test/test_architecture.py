"""The package graph as docs/architecture.md draws it: layers, no circles, pure cores, the contract.

Reads every module's imports with ``ast`` (nothing is imported), so it checks the code as written,
including imports inside functions.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from mecanum_description import interfaces

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {
    "mecanum_description": 0,
    "mecanum_kinematics": 1,
    "mecanum_sim": 2,
    "mecanum_trajectory": 2,
    "mecanum_hw": 2,
    "mecanum_bringup": 3,
}
"""Imports only go down (or stay inside a package)."""

# Modules that talk to ROS; everything else in a package is a pure core (no rclpy, no messages).
ROS_MODULE = re.compile(r"(_node|graph|runner|replay|cli|__main__)$|\.ros_[a-z_]+$|launch\.")
ROS_IMPORTS = (
    "rclpy",
    "geometry_msgs",
    "nav_msgs",
    "sensor_msgs",
    "std_msgs",
    "std_srvs",
    "rosgraph_msgs",
    "diagnostic_msgs",
    "rcl_interfaces",
    "builtin_interfaces",
    "tf2_ros",
    "launch",
    "launch_ros",
)


def _modules() -> dict[str, Path]:
    found = {}
    for package in LAYERS:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(p for p in parts if p != "__init__")
            found[name] = path
    return found


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


MODULES = _modules()


def _internal_imports(name: str) -> set[str]:
    return {i for i in _imports(MODULES[name]) if i in MODULES and i != name}


def test_imports_only_go_down_the_layers() -> None:
    wrong = []
    for name, path in MODULES.items():
        package = name.split(".")[0]
        for imported in _imports(path):
            target = imported.split(".")[0]
            if target in LAYERS and target != package and LAYERS[target] >= LAYERS[package]:
                wrong.append(f"{name} imports {imported}")
    assert not wrong, "imports from the same or a higher layer:\n" + "\n".join(sorted(wrong))


def test_no_import_circles() -> None:
    graph = {name: _internal_imports(name) for name in MODULES}
    # A package's __init__ re-exporting its modules is not a circle of logic: drop edges into
    # package roots (``mecanum_x``) from their own submodules.
    for name, targets in graph.items():
        graph[name] = {t for t in targets if not name.startswith(t + ".")}
    circles = []
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for target in sorted(graph[node]):
            if state.get(target) == 1:
                circles.append(" -> ".join([*stack[stack.index(target) :], target]))
            elif target not in state:
                visit(target, [*stack, target])
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])
    assert not circles, "import circles:\n" + "\n".join(circles)


@pytest.mark.parametrize(
    "name", sorted(n for n in MODULES if not ROS_MODULE.search(n) and "launch" not in n)
)
def test_pure_modules_import_no_ros(name: str) -> None:
    ros = sorted(i for i in _imports(MODULES[name]) if i.split(".")[0] in ROS_IMPORTS)
    assert not ros, f"{name} is a pure module but imports {ros}"


@pytest.mark.parametrize("name", sorted(n for n in MODULES if n.endswith("_node")))
def test_node_files_are_wiring_only(name: str) -> None:
    lines = MODULES[name].read_text(encoding="utf-8").count("\n")
    assert lines <= 150, f"{name}: {lines} lines; a node file is wiring only (at most 150)"


def test_no_absolute_topic_names_outside_the_contract() -> None:
    names = {t.absolute for t in interfaces.TOPICS if not t.name.startswith("/")}
    found = []
    for name, path in MODULES.items():
        if name == "mecanum_description.interfaces":
            continue
        text = path.read_text(encoding="utf-8")
        found += [f"{name}: {topic}" for topic in names if f'"{topic}"' in text]
    assert not found, "topic names written out instead of taken from the contract:\n" + "\n".join(
        found
    )


def test_every_contract_topic_has_both_ends_or_is_recorded() -> None:
    for topic in interfaces.TOPICS:
        assert topic.publishers, topic.name
        assert re.fullmatch(r"[a-z_]+/msg/[A-Za-z]+", topic.type), topic.type
    assert interfaces.topic_by_name("/odom") is interfaces.ODOM
    assert interfaces.ODOM.under("/r1") == "/r1/odom"
    assert interfaces.CLOCK.under("/r1") == "/clock"


def test_architecture_doc_holds_the_generated_contract() -> None:
    doc = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    assert interfaces.markdown_table() in doc, (
        "docs/architecture.md is out of date: regenerate its contract section with "
        "`python -m mecanum_description.interfaces --markdown`"
    )
