"""``mecanum_record``: record topics to a rosbag2 bag with raw (serialized) subscriptions.

Wiring only: the parameters (:class:`~mecanum_bringup.recorder.RecorderParams`), a
:class:`~mecanum_bringup.recorder_graph.BagRecorder` on this node, and the command line. The logic
(topics, QoS choice, writing) is in :mod:`mecanum_bringup.recorder`.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args

from mecanum_bringup.recorder import (
    DEFAULT_TOPICS,
    RecorderParams,
    default_bag_path,
    reindex_command,
)
from mecanum_bringup.recorder_graph import BagRecorder
from mecanum_kinematics.ros_main import spin_node
from mecanum_kinematics.ros_params import declare_node_params

__all__ = ["BagRecorder", "RecorderNode", "build_parser", "main"]


class RecorderNode(Node):
    """The ``mecanum_record`` node: a :class:`BagRecorder` on a node of its own."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("mecanum_record", **node_kwargs)
        p = declare_node_params(self, RecorderParams)
        output = Path(p.output) if p.output else default_bag_path()
        self.recorder = BagRecorder(
            self, p.topics, output, storage=p.storage, poll_period_s=p.poll_period_s
        )
        self.recorder.start()
        self.get_logger().info(f"writing {output}")

    def destroy_node(self) -> None:
        """Close the bag (every message received so far is in it), then destroy the node."""
        counts = self.recorder.stop()
        total = sum(counts.values())
        print(f"mecanum_record: {self.recorder.path}: {total} messages", file=sys.stderr)
        super().destroy_node()


def record_until_signal(node: RecorderNode) -> int:
    """Spin until SIGINT or SIGTERM, then take what DDS has delivered already, then return 0.

    rclpy's own handlers would shut the context down at once and drop the messages still
    queued in the subscriptions (delivered and acknowledged, not yet taken): a burst just
    before Ctrl-C would be missing from the bag. Here the signal only ends the spin; the
    queues are drained (bounded: 2 s) before the node closes the bag.
    """
    stop = threading.Event()
    handlers = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
        deadline, quiet = time.monotonic() + 2.0, 0
        while quiet < 3 and time.monotonic() < deadline:  # three idle spins: nothing left
            before = sum(node.recorder.counts().values())
            executor.spin_once(timeout_sec=0.02)
            quiet = quiet + 1 if sum(node.recorder.counts().values()) == before else 0
    finally:
        executor.remove_node(node)
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``mecanum_record`` argument parser."""
    parser = argparse.ArgumentParser(
        prog="mecanum_record",
        description="Record ROS 2 topics to a rosbag2 bag (serialized messages, written as "
        "rosbag2 Jazzy writes them). Ctrl-C or SIGTERM closes the bag cleanly; after a kill at "
        "most the last second is lost and --reindex repairs the bag.",
    )
    parser.add_argument(
        "topics",
        nargs="*",
        help=f"topics to record (default: {' '.join(DEFAULT_TOPICS)})",
    )
    parser.add_argument("-o", "--output", metavar="DIR", help="bag directory to create")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), help="bag format (mcap)")
    parser.add_argument("--poll-period", type=float, metavar="S", help="graph poll period, s (0.5)")
    parser.add_argument(
        "--reindex",
        metavar="BAG",
        type=Path,
        help="repair a bag left unclosed (rebuild metadata.yaml and the MCAP summary) and exit",
    )
    return parser


def main(args: list[str] | None = None) -> int:
    """Console script ``mecanum_record``."""
    argv = list(args if args is not None else sys.argv)
    options = build_parser().parse_args(remove_ros_args(argv)[1:])
    if options.reindex is not None:
        return reindex_command(options.reindex, out=sys.stdout, err=sys.stderr)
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

    return spin_node(
        lambda: RecorderNode(parameter_overrides=overrides), argv, run=record_until_signal
    )


if __name__ == "__main__":
    sys.exit(main())
