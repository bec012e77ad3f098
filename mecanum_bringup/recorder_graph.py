"""The ROS side of the recorder: raw subscriptions on any node, feeding a :class:`BagSink`.

:class:`BagRecorder` attaches to a node (the runner uses its own, ``mecanum_record`` its
:class:`~mecanum_bringup.recorder_node.RecorderNode`): it polls the graph for the wanted topics,
subscribes with ``raw=True`` and a QoS every publisher satisfies, and hands the serialized bytes
and the publishers' QoS profiles to the sink. The logic is in :mod:`mecanum_bringup.recorder`.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rclpy.clock import Clock
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from mecanum_bringup.bagio.metadata import OfferedQos
from mecanum_bringup.recorder import BagSink, Storage, choose_qos


def offered_qos(profile: QoSProfile) -> OfferedQos:
    """A publisher's QoS (from the graph) as rosbag2 records it in ``offered_qos_profiles``."""
    return OfferedQos(
        history=profile.history.name.lower(),
        depth=int(profile.depth),
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        deadline_ns=int(profile.deadline.nanoseconds),
        lifespan_ns=int(profile.lifespan.nanoseconds),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration_ns=int(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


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
            infos = self._node.get_publishers_info_by_topic(topic)
            publishers = [
                (
                    i.qos_profile.reliability == ReliabilityPolicy.RELIABLE,
                    i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                )
                for i in infos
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
            sink.add_topic(topic, msgtype, [offered_qos(i.qos_profile) for i in infos])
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
