"""The pure part of the bag recorder: which topics, which QoS, and the rosbag2 writer.

The ROS side (:mod:`mecanum_bringup.recorder_node`) subscribes with ``raw=True`` and hands the
serialized bytes to :class:`BagSink`, which writes them with ``rosbags`` in rosbag2 format
(version 9 metadata, as ``ros2 bag info`` reads it; MCAP by default, sqlite3 on request). No
message object is built, so recording costs a few microseconds per message.

Bag timestamps are the recorder node's clock at reception (simulated time when the node runs with
``use_sim_time``); the header stamps inside the messages are kept as published, and the analysis
uses those.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from datetime import datetime, timezone
from enum import Enum
from pathlib import Path

from rosbags.interfaces import Connection
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

from mecanum_bringup import bagio
from mecanum_bringup.errors import RecorderError
from mecanum_description.interfaces import (
    CMD_VEL,
    GROUND_TRUTH_ODOM,
    IMU,
    JOINT_STATES,
    ODOM,
    TRAJECTORY_PATH,
    TRAJECTORY_REFERENCE,
    TRAJECTORY_STATUS,
    WHEEL_COMMANDS,
)
from mecanum_kinematics.params import NodeParams, ParamSpec, param

DEFAULT_TOPICS: tuple[str, ...] = tuple(
    t.name
    for t in (
        CMD_VEL,
        WHEEL_COMMANDS,
        JOINT_STATES,
        ODOM,
        GROUND_TRUTH_ODOM,
        IMU,
        TRAJECTORY_REFERENCE,
        TRAJECTORY_STATUS,
    )
)

#: Topics whose publishers keep their last message for late subscribers (transient local).
LATCHED_TOPICS: frozenset[str] = frozenset({TRAJECTORY_PATH.absolute, "/robot_description"})

#: Subscription queue depth: a burst of this many messages is absorbed while the executor is
#: busy; with reliable QoS, DDS keeps the rest in the publisher's history.
QUEUE_DEPTH = 1000


class Storage(Enum):
    """rosbag2 storage plugin."""

    MCAP = "mcap"
    SQLITE3 = "sqlite3"


@dataclass(frozen=True)
class RecorderParams(NodeParams):
    """The ``mecanum_record`` node's parameters, declared once."""

    topics: tuple[str, ...] = param(
        DEFAULT_TOPICS, "topics to record (relative names resolve in the node's namespace)"
    )
    output: str = param("", "bag directory to create; empty: ./mecanum_<UTC date-time>")
    storage: str = param("mcap", "rosbag2 storage plugin", choices=("mcap", "sqlite3"))
    poll_period_s: float = param(
        0.5, "period of the graph poll that picks up topics appearing later, s", 0.05, 10.0
    )


RECORDER_PARAMS: tuple[ParamSpec, ...] = RecorderParams.specs()


@dataclass(frozen=True)
class QosChoice:
    """The QoS a subscription asks for, matched to the topic's publishers.

    Attributes:
        reliable: Reliable (True) or best effort (False).
        transient_local: Transient-local durability (receive a latched last message).
        depth: Keep-last queue depth.
    """

    reliable: bool
    transient_local: bool
    depth: int = QUEUE_DEPTH


def choose_qos(topic: str, publishers: list[tuple[bool, bool]]) -> QosChoice:
    """The most demanding QoS every publisher of ``topic`` still satisfies.

    A reliable subscription receives nothing from a best-effort publisher, and a transient-local
    one nothing from a volatile publisher, so each is asked for only when all publishers offer it.

    Args:
        topic: Topic name.
        publishers: ``(reliable, transient_local)`` of each publisher seen in the graph.
    """
    if not publishers:
        return QosChoice(reliable=True, transient_local=topic in LATCHED_TOPICS)
    return QosChoice(
        reliable=all(r for r, _ in publishers),
        transient_local=all(t for _, t in publishers),
    )


def default_bag_path(now: datetime | None = None) -> Path:
    """``./mecanum_YYYYmmdd_HHMMSS`` (UTC), like ``ros2 bag record``'s default name."""
    stamp = (now or datetime.now(timezone.utc)).strftime("%Y%m%d_%H%M%S")
    return Path(f"mecanum_{stamp}")


class BagSink:
    """A thread-safe rosbag2 writer for serialized messages, one connection per topic.

    Args:
        path: Bag directory to create (must not exist).
        storage: Storage plugin.

    Raises:
        RecorderError: The bag cannot be created.
    """

    def __init__(self, path: Path | str, *, storage: Storage = Storage.MCAP) -> None:
        self.path = Path(path)
        self._lock = threading.Lock()
        self._connections: dict[str, Connection] = {}
        self._counts: dict[str, int] = {}
        self._closed = False
        plugin = StoragePlugin.MCAP if storage is Storage.MCAP else StoragePlugin.SQLITE3
        try:
            self._writer = Writer(self.path, version=9, storage_plugin=plugin)
            self._writer.open()
        except (WriterError, OSError) as err:
            msg = f"cannot create bag {self.path}: {err}"
            raise RecorderError(msg) from err

    @staticmethod
    def knows_type(msgtype: str) -> bool:
        """Whether the Jazzy typestore has ``msgtype`` (needed for the bag's msgdef and hash)."""
        return msgtype in bagio.typestore().types

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Register ``topic`` (once) with its message type.

        Raises:
            RecorderError: The type is unknown to the typestore, or the bag is closed.
        """
        with self._lock:
            if topic in self._connections:
                return
            if self._closed:
                msg = f"bag {self.path} is closed"
                raise RecorderError(msg)
            if not self.knows_type(msgtype):
                msg = f"{topic}: message type {msgtype} is unknown to the ROS 2 Jazzy typestore"
                raise RecorderError(msg)
            self._connections[topic] = self._writer.add_connection(
                topic, msgtype, typestore=bagio.typestore()
            )
            self._counts[topic] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Write one serialized message of a registered topic (ignored after :meth:`close`)."""
        with self._lock:
            if self._closed:
                return
            self._writer.write(self._connections[topic], timestamp_ns, data)
            self._counts[topic] += 1

    @property
    def topics(self) -> tuple[str, ...]:
        """The registered topics."""
        with self._lock:
            return tuple(self._connections)

    def counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        with self._lock:
            return dict(self._counts)

    def close(self) -> dict[str, int]:
        """Finish the bag (index, footer, ``metadata.yaml``); safe to call twice.

        Returns:
            Messages written per topic.
        """
        with self._lock:
            if not self._closed:
                self._closed = True
                self._writer.close()
            return dict(self._counts)
