"""The interface contract: every topic and service of the graph, its type and its QoS, once.

Both ends of every topic take the name and the QoS from here, so depths, reliabilities and
durabilities always match. Names are node-relative (``cmd_vel``, not ``/cmd_vel``): under a
namespace (``--ros-args -r __ns:=/r1``) a whole graph runs beside another robot's. Pure: no rclpy;
:func:`mecanum_kinematics.ros_convert.qos_profile` turns a :class:`QosSpec` into an rclpy profile.
The data-flow tables of ``docs/architecture.md`` are generated from this module (``python -m
mecanum_description.interfaces --update-doc docs/architecture.md``; a test checks they match).
"""

from __future__ import annotations

import argparse
import enum
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path


class Reliability(enum.Enum):
    """DDS reliability of a topic."""

    RELIABLE = "reliable"
    BEST_EFFORT = "best_effort"


class Durability(enum.Enum):
    """DDS durability of a topic."""

    VOLATILE = "volatile"
    TRANSIENT_LOCAL = "transient_local"


@dataclass(frozen=True)
class QosSpec:
    """A keep-last QoS profile.

    Attributes:
        depth: Keep-last queue depth.
        reliability: Reliable or best effort.
        durability: Volatile, or transient-local (a late subscriber gets the last sample).
    """

    depth: int
    reliability: Reliability = Reliability.RELIABLE
    durability: Durability = Durability.VOLATILE


STATE = QosSpec(depth=10)
"""Low-rate state and recorded streams (battery, diagnostics, reference): every sample,
in order. Fast DDS repairs a loss within a NACK round with the shipped profile
(:mod:`mecanum_description.dds`)."""
SENSOR = QosSpec(depth=10, reliability=Reliability.BEST_EFFORT)
"""High-rate state (joint states, odometry, IMU, clock): best effort, keep-last. Over a lossy link a
newer sample replaces a lost one; reliable delivery would hold every later sample back until the
lost one is resent (``docs/reliability.md``). A reliable subscriber gets nothing from these
publishers: subscribe with this QoS (``qos_profile(ODOM.qos)``)."""
COMMANDS = QosSpec(depth=100)
"""Commands: reliable, every one (in lockstep each releases a step; the tracker knows the drive
hears it once its first command is acknowledged); 0.1 s at 1 kHz, so a stalled process delays
commands instead of dropping them (``test/integration/test_rel_load.py``)."""
LATCHED = QosSpec(depth=1, durability=Durability.TRANSIENT_LOCAL)
"""Published once or rarely, kept for late subscribers (the path, the run status)."""


@dataclass(frozen=True)
class Topic:
    """One topic of the graph.

    Attributes:
        name: Node-relative name.
        type: Message type, ``package/msg/Name``.
        qos: The QoS both ends use.
        publishers: Nodes that publish it.
        subscribers: Nodes that subscribe to it.
        description: What it carries, with units.
    """

    name: str
    type: str
    qos: QosSpec
    publishers: tuple[str, ...]
    subscribers: tuple[str, ...]
    description: str

    @property
    def absolute(self) -> str:
        """The name without a namespace (``/cmd_vel``): what a bag of a default graph holds."""
        return self.name if self.name.startswith("/") else "/" + self.name

    def under(self, namespace: str) -> str:
        """The fully qualified name under a namespace (``/r1`` -> ``/r1/cmd_vel``)."""
        if self.name.startswith("/"):
            return self.name
        ns = namespace.strip("/")
        return f"/{ns}/{self.name}" if ns else "/" + self.name


@dataclass(frozen=True)
class Service:
    """One service of the graph (``~/`` names are private to their node)."""

    name: str
    type: str
    server: str
    description: str


CMD_VEL = Topic(
    "cmd_vel",
    "geometry_msgs/msg/Twist",
    COMMANDS,
    ("trajectory_tracker", "mecanum_teleop"),
    ("mecanum_drive",),
    "body twist command, m/s and rad/s (TwistStamped with use_stamped_cmd_vel)",
)
WHEEL_COMMANDS = Topic(
    "wheel_commands",
    "sensor_msgs/msg/JointState",
    COMMANDS,
    ("mecanum_drive",),
    ("mecanum_sim", "mecanum_hw"),
    "wheel speeds FL FR RL RR, rad/s; stamp = the state it answers (lockstep)",
)
JOINT_STATES = Topic(
    "joint_states",
    "sensor_msgs/msg/JointState",
    SENSOR,
    ("mecanum_sim", "mecanum_hw"),
    ("mecanum_drive",),
    "wheel positions (rad, not wrapped) and speeds (rad/s)",
)
ODOM = Topic(
    "odom",
    "nav_msgs/msg/Odometry",
    SENSOR,
    ("mecanum_drive",),
    ("trajectory_tracker",),
    "wheel (+ IMU) odometry with covariance, odom -> base_link",
)
GROUND_TRUTH_ODOM = Topic(
    "ground_truth/odom",
    "nav_msgs/msg/Odometry",
    SENSOR,
    ("mecanum_sim",),
    ("trajectory_tracker",),
    "true pose and body twist of the simulated robot",
)
IMU = Topic(
    "imu",
    "sensor_msgs/msg/Imu",
    SENSOR,
    ("mecanum_sim", "mecanum_hw"),
    ("mecanum_drive",),
    "orientation, angular velocity (rad/s), linear acceleration (m/s^2)",
)
CLOCK = Topic(
    "/clock",
    "rosgraph_msgs/msg/Clock",
    SENSOR,
    ("mecanum_sim",),
    ("every node with use_sim_time",),
    "simulated time (absolute, as ROS's time source is; a second simulated robot remaps it)",
)
BATTERY_STATE = Topic(
    "battery_state",
    "sensor_msgs/msg/BatteryState",
    STATE,
    ("mecanum_hw",),
    (),
    "battery voltage, V",
)
DIAGNOSTICS = Topic(
    "/diagnostics",
    "diagnostic_msgs/msg/DiagnosticArray",
    STATE,
    ("mecanum_hw",),
    (),
    "link, board and per-servo health (absolute: ROS's diagnostics aggregator listens there)",
)
TRAJECTORY_REFERENCE = Topic(
    "trajectory/reference",
    "nav_msgs/msg/Odometry",
    STATE,
    ("trajectory_tracker",),
    (),
    "desired pose and twist at the time of each command",
)
TRAJECTORY_PATH = Topic(
    "trajectory/path",
    "nav_msgs/msg/Path",
    LATCHED,
    ("trajectory_tracker",),
    (),
    "the whole reference path",
)
TRAJECTORY_STATUS = Topic(
    "trajectory/status",
    "std_msgs/msg/String",
    LATCHED,
    ("trajectory_tracker",),
    (),
    "run state (waiting, running, done, aborted) and the tracker's own error figures, JSON",
)

JOY = Topic(
    "joy",
    "sensor_msgs/msg/Joy",
    STATE,
    ("joy_node",),
    ("mecanum_teleop",),
    "gamepad axes (-1..1) and buttons from the ROS joy driver (external); see mecanum_teleop",
)

TOPICS: tuple[Topic, ...] = (
    CMD_VEL,
    WHEEL_COMMANDS,
    JOINT_STATES,
    ODOM,
    GROUND_TRUTH_ODOM,
    IMU,
    CLOCK,
    BATTERY_STATE,
    DIAGNOSTICS,
    TRAJECTORY_REFERENCE,
    TRAJECTORY_PATH,
    TRAJECTORY_STATUS,
    JOY,
)
"""Every topic of the graph."""

MOTOR_POWER = Service(
    "motor_power", "std_srvs/srv/SetBool", "mecanum_hw", "servo torque on/off (re-arms the servos)"
)
RESET_ODOMETRY = Service(
    "~/reset_odometry", "std_srvs/srv/Trigger", "mecanum_drive", "odometry back to initial pose"
)
RESET_SIMULATION = Service(
    "~/reset", "std_srvs/srv/Trigger", "mecanum_sim", "robot back to its initial pose"
)
SERVICES: tuple[Service, ...] = (MOTOR_POWER, RESET_ODOMETRY, RESET_SIMULATION)
"""Every service of the graph."""


def topic_by_name(name: str) -> Topic:
    """The topic of a node-relative or absolute name (``odom`` or ``/odom``).

    Raises:
        KeyError: No topic of the contract has that name.
    """
    bare = name.lstrip("/")
    for topic in TOPICS:
        if topic.name == bare:
            return topic
    raise KeyError(name)


def _qos_text(qos: QosSpec) -> str:
    return f"{qos.reliability.value}, {qos.durability.value}, depth {qos.depth}"


def markdown_table() -> str:
    """The contract as Markdown tables (topics, then services)."""
    lines = [
        "| topic | type | QoS | published by | subscribed by | carries |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| `{t.name}` | `{t.type}` | {_qos_text(t.qos)} | {', '.join(t.publishers) or '-'} "
        f"| {', '.join(t.subscribers) or '- (recorded)'} | {t.description} |"
        for t in TOPICS
    ]
    lines += ["", "| service | type | server | does |", "|---|---|---|---|"]
    lines += [f"| `{s.name}` | `{s.type}` | {s.server} | {s.description} |" for s in SERVICES]
    return "\n".join(lines) + "\n"


DOC_BEGIN = "<!-- contract:begin (generated: python -m mecanum_description.interfaces) -->"
DOC_END = "<!-- contract:end -->"


def update_doc(path: Path) -> bool:
    """Rewrite the generated contract section of a Markdown file; True if it changed.

    Raises:
        ValueError: The file lacks the begin/end markers.
    """
    text = path.read_text(encoding="utf-8")
    if DOC_BEGIN not in text or DOC_END not in text:
        msg = f"{path} has no '{DOC_BEGIN}' ... '{DOC_END}' section"
        raise ValueError(msg)
    head, rest = text.split(DOC_BEGIN, 1)
    _, tail = rest.split(DOC_END, 1)
    new = f"{head}{DOC_BEGIN}\n{markdown_table()}{DOC_END}{tail}"
    if new != text:
        path.write_text(new, encoding="utf-8")
    return new != text


def main(argv: Sequence[str] | None = None) -> int:
    """Print the contract, or update the doc that shows it."""
    parser = argparse.ArgumentParser(
        prog="python -m mecanum_description.interfaces",
        description="Print the topics and services of the mecanum graph (the interface contract).",
    )
    parser.add_argument("--markdown", action="store_true", help="as Markdown tables")
    parser.add_argument(
        "--update-doc",
        type=Path,
        metavar="FILE",
        help="rewrite the generated contract section of FILE (docs/architecture.md)",
    )
    args = parser.parse_args(argv)
    if args.update_doc is not None:
        changed = update_doc(args.update_doc)
        sys.stdout.write(f"{args.update_doc}: {'updated' if changed else 'up to date'}\n")
    elif args.markdown:
        sys.stdout.write(markdown_table())
    else:
        for t in TOPICS:
            sys.stdout.write(f"{t.name:22s} {t.type:36s} {_qos_text(t.qos)}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
