"""``mecanum_record``: record topics to a rosbag2 bag with raw (serialized) subscriptions.

:class:`BagRecorder` attaches to any node (the runner uses its own); :class:`RecorderNode` is the
node of the console script. The logic (topics, QoS choice, writing) is in
:mod:`mecanum_bringup.recorder`.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rclpy.clock import Clock
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args

from mecanum_bringup.recorder import (
    DEFAULT_TOPICS,
    RECORDER_PARAMS,
    BagSink,
    Storage,
    choose_qos,
    default_bag_path,
)
from mecanum_kinematics.ros_main import spin_node
from mecanum_kinematics.ros_params import declare_parameters


def _message_class(msgtype: str) -> Any:
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


class BagRecorder:
    """Records ``topics`` seen by ``node`` into a new bag; topics that appear later are added.

    Args:
        node: The node that owns the subscriptions and the graph-poll timer.
        topics: Topics to record.
        output: Bag directory to create.
        storage: ``"mcap"`` or ``"sqlite3"``.
        poll_period_s: Period of the graph poll, s.
        clock: Clock of the bag timestamps (default: the node's). In-process, the runner passes
            the graph's sim-time clock so that the recorder need not subscribe to /clock itself.
    """

    def __init__(
        self,
        node: Node,
        topics: Sequence[str],
        output: Path | str,
        *,
        storage: str = "mcap",
        poll_period_s: float = 0.5,
        clock: Clock | None = None,
    ) -> None:
        self._node = node
        self._clock = clock if clock is not None else node.get_clock()
        # Relative names (the contract's) resolve in the node's namespace: /r1/odom under /r1.
        self._wanted = list(dict.fromkeys(node.resolve_topic_name(t) for t in topics))
        self._output = Path(output)
        self._storage = Storage(storage)
        self._poll_period_s = poll_period_s
        self._sink: BagSink | None = None
        self._subscriptions: list[Any] = []
        self._skipped: set[str] = set()
        self._timer: Any = None

    @property
    def path(self) -> Path:
        """The bag directory."""
        return self._output

    def start(self) -> None:
        """Create the bag, subscribe to the topics present now, and start polling the graph."""
        self._sink = BagSink(self._output, storage=self._storage)
        self.poll()
        self._timer = self._node.create_timer(self._poll_period_s, self.poll)

    def poll(self) -> None:
        """Subscribe to wanted topics that now have a publisher (called by the timer)."""
        sink = self._sink
        if sink is None:
            return
        recorded = set(sink.topics)
        for topic, types in self._node.get_topic_names_and_types():
            if topic not in self._wanted or topic in recorded or topic in self._skipped:
                continue
            msgtype = types[0]
            if not BagSink.knows_type(msgtype):
                self._skipped.add(topic)
                self._node.get_logger().warning(
                    f"not recording {topic}: type {msgtype} unknown to the Jazzy typestore"
                )
                continue
            publishers = [
                (
                    p.qos_profile.reliability == ReliabilityPolicy.RELIABLE,
                    p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                )
                for p in self._node.get_publishers_info_by_topic(topic)
            ]
            if not publishers:
                continue  # only a subscriber so far: wait for a publisher to match its QoS
            choice = choose_qos(topic, publishers)
            qos = QoSProfile(
                depth=choice.depth,
                reliability=ReliabilityPolicy.RELIABLE
                if choice.reliable
                else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL
                if choice.transient_local
                else DurabilityPolicy.VOLATILE,
            )
            sink.add_topic(topic, msgtype)
            self._subscriptions.append(
                self._node.create_subscription(
                    _message_class(msgtype), topic, self._writer_for(topic), qos, raw=True
                )
            )
            self._node.get_logger().info(f"recording {topic} ({msgtype})")

    def _writer_for(self, topic: str) -> Any:
        clock = self._clock

        def write(data: bytes) -> None:
            if self._sink is not None:
                self._sink.write(topic, clock.now().nanoseconds, data)

        return write

    def counts(self) -> dict[str, int]:
        """Messages recorded per topic so far."""
        return self._sink.counts() if self._sink is not None else {}

    def stop(self) -> dict[str, int]:
        """Stop subscribing and close the bag; safe to call twice.

        Returns:
            Messages recorded per topic.
        """
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None
        for sub in self._subscriptions:
            self._node.destroy_subscription(sub)
        self._subscriptions.clear()
        sink, self._sink = self._sink, None
        return sink.close() if sink is not None else {}


class RecorderNode(Node):
    """The ``mecanum_record`` node: a :class:`BagRecorder` on a node of its own."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("mecanum_record", **node_kwargs)
        p = declare_parameters(self, RECORDER_PARAMS)
        output = Path(str(p["output"])) if p["output"] else default_bag_path()
        self.recorder = BagRecorder(
            self,
            [str(t) for t in p["topics"]],  # type: ignore[union-attr]
            output,
            storage=str(p["storage"]),
            poll_period_s=float(p["poll_period_s"]),  # type: ignore[arg-type]
        )
        self.recorder.start()
        self.get_logger().info(f"writing {output}")

    def destroy_node(self) -> None:
        """Close the bag (every message received so far is in it), then destroy the node."""
        counts = self.recorder.stop()
        total = sum(counts.values())
        print(f"mecanum_record: {self.recorder.path}: {total} messages", file=sys.stderr)
        super().destroy_node()


def build_parser() -> argparse.ArgumentParser:
    """The ``mecanum_record`` argument parser."""
    parser = argparse.ArgumentParser(
        prog="mecanum_record",
        description="Record ROS 2 topics to a rosbag2 bag (serialized messages, via rosbags). "
        "Ctrl-C or SIGTERM closes the bag cleanly.",
    )
    parser.add_argument(
        "topics",
        nargs="*",
        help=f"topics to record (default: {' '.join(DEFAULT_TOPICS)})",
    )
    parser.add_argument("-o", "--output", metavar="DIR", help="bag directory to create")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), help="bag format (mcap)")
    parser.add_argument("--poll-period", type=float, metavar="S", help="graph poll period, s (0.5)")
    return parser


def main(args: list[str] | None = None) -> int:
    """Console script ``mecanum_record``."""
    argv = list(args if args is not None else sys.argv)
    options = build_parser().parse_args(remove_ros_args(argv)[1:])
    if options.output and Path(options.output).exists():
        print(f"error: {options.output} exists already", file=sys.stderr)
        return 1
    # Only options given on the command line override: overrides win over ``--ros-args -p``, so
    # overriding every parameter would silently ignore (and never validate) the ROS arguments.
    given = {
        "topics": list(options.topics) or None,
        "output": options.output,
        "storage": options.storage,
        "poll_period_s": options.poll_period,
    }
    overrides = [Parameter(name, value=value) for name, value in given.items() if value is not None]

    return spin_node(lambda: RecorderNode(parameter_overrides=overrides), argv)


if __name__ == "__main__":
    sys.exit(main())
