"""The pure part of the bag recorder: which topics, which QoS, and the rosbag2 writer.

The ROS side (:mod:`mecanum_bringup.recorder_graph`) subscribes with ``raw=True`` and hands the
serialized bytes and the publishers' QoS to :class:`BagSink`, which writes them as rosbag2 Jazzy
does (version 9 metadata; MCAP by default, sqlite3 on request), flushing to disk at least twice a
second so that a killed recorder leaves a bag that ``mecanum_record --reindex`` repairs. No
message object is built, so recording costs a few microseconds per message.

Bag timestamps are the recorder node's clock at reception (simulated time when the node runs with
``use_sim_time``); the header stamps inside the messages are kept as published, and the analysis
uses those.
"""

from __future__ import annotations

import sqlite3
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from enum import Enum
from pathlib import Path
from typing import Protocol, TextIO

from mecanum_bringup import bagio
from mecanum_bringup.bagio.metadata import BagMetadata, OfferedQos, TopicRecord
from mecanum_bringup.bagio.reindex import reindex
from mecanum_bringup.bagio.writer_mcap import McapWriter, TopicSpec
from mecanum_bringup.bagio.writer_sqlite3 import Sqlite3Writer
from mecanum_bringup.errors import BagError, RecorderError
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

#: Period of the bag's flush to disk, s: a kill loses at most this much of the recording.
FLUSH_PERIOD_S = 0.5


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
    """A thread-safe, crash-safe rosbag2 writer for serialized messages, one channel per topic.

    The bag is written as rosbag2 Jazzy writes it (``bagio.writer_mcap`` /
    ``bagio.writer_sqlite3``: publishers' QoS, type hashes, ``ros_distro: jazzy``). A background
    thread flushes every ``flush_period_s`` (MCAP: writes the open chunk; sqlite3: commits), so a
    SIGKILL loses at most the messages received in the last ``flush_period_s`` plus one write;
    ``mecanum_record --reindex`` then rebuilds the summary and ``metadata.yaml``.

    Args:
        path: Bag directory to create (must not exist).
        storage: Storage plugin.
        flush_period_s: Longest time a received message stays in memory, s.

    Raises:
        RecorderError: The bag cannot be created.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        storage: Storage = Storage.MCAP,
        flush_period_s: float = FLUSH_PERIOD_S,
    ) -> None:
        self.path = Path(path)
        self.storage = storage
        self._lock = threading.Lock()
        self._topics: dict[str, tuple[int, TopicSpec]] = {}
        self._counts: dict[str, int] = {}
        self._first_ns: int | None = None
        self._last_ns = 0
        self._closed = False
        self._file_name = f"{self.path.name}_0.{'mcap' if storage is Storage.MCAP else 'db3'}"
        try:
            self.path.mkdir(parents=True, exist_ok=False)
            file_path = self.path / self._file_name
            self._writer: StorageWriter = (
                McapWriter(file_path) if storage is Storage.MCAP else Sqlite3Writer(file_path)
            )
        except (OSError, sqlite3.Error) as err:
            msg = f"cannot create bag {self.path}: {err}"
            raise RecorderError(msg) from err
        self._stop = threading.Event()
        self._flusher = threading.Thread(
            target=self._flush_loop, args=(flush_period_s,), name="bag-flush", daemon=True
        )
        self._flusher.start()

    def _flush_loop(self, period_s: float) -> None:
        while not self._stop.wait(period_s):
            self.flush()

    def flush(self) -> None:
        """Put every message written so far on disk (called by the flush thread).

        The ``fsync`` runs outside the lock, so that writes (the subscription callbacks) never
        wait for the disk.
        """
        with self._lock:
            if self._closed:
                return
            self._writer.flush()
        self._writer.sync()

    @staticmethod
    def knows_type(msgtype: str) -> bool:
        """Whether the Jazzy typestore has ``msgtype`` (needed for the bag's msgdef and hash)."""
        return msgtype in bagio.typestore().types

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[OfferedQos] = ()) -> None:
        """Register ``topic`` (once) with its message type and its publishers' QoS.

        Raises:
            RecorderError: The type is unknown to the typestore, or the bag is closed.
        """
        with self._lock:
            if topic in self._topics:
                return
            if self._closed:
                msg = f"bag {self.path} is closed"
                raise RecorderError(msg)
            spec = topic_spec(topic, msgtype, offered_qos)
            self._topics[topic] = (self._writer.add_channel(spec), spec)
            self._counts[topic] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Write one serialized message of a registered topic (ignored after :meth:`close`)."""
        with self._lock:
            if self._closed:
                return
            self._writer.write(self._topics[topic][0], timestamp_ns, data, timestamp_ns)
            self._counts[topic] += 1
            if self._first_ns is None or timestamp_ns < self._first_ns:
                self._first_ns = timestamp_ns
            self._last_ns = max(self._last_ns, timestamp_ns)

    @property
    def topics(self) -> tuple[str, ...]:
        """The registered topics."""
        with self._lock:
            return tuple(self._topics)

    def counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        with self._lock:
            return dict(self._counts)

    def metadata(self) -> BagMetadata:
        """The bag's metadata as it stands."""
        with self._lock:
            return self._metadata()

    def _metadata(self) -> BagMetadata:
        start = self._first_ns or 0
        return BagMetadata(
            storage_identifier=self.storage.value,
            relative_file_paths=(self._file_name,),
            starting_time_ns=start,
            duration_ns=max(0, self._last_ns - start),
            topics=tuple(
                TopicRecord(
                    name,
                    spec.msgtype,
                    self._counts[name],
                    spec.offered_qos_profiles,
                    spec.type_hash,
                )
                for name, (_, spec) in self._topics.items()
            ),
        )

    def close(self) -> dict[str, int]:
        """Finish the bag (summary, footer, ``metadata.yaml``); safe to call twice.

        Returns:
            Messages written per topic.
        """
        self._stop.set()
        with self._lock:
            if not self._closed:
                self._closed = True
                metadata = self._metadata()
                try:
                    self._writer.close(metadata)
                    metadata.write(self.path)
                except (OSError, sqlite3.Error) as err:
                    msg = f"cannot close bag {self.path}: {err}"
                    raise RecorderError(msg) from err
            return dict(self._counts)


class StorageWriter(Protocol):
    """One storage file of a bag (``bagio.writer_mcap.McapWriter``, ``writer_sqlite3``)."""

    def add_channel(self, topic: TopicSpec) -> int:
        """Register a topic on disk at once; returns its channel (topic) id."""

    def write(self, channel_id: int, log_time_ns: int, data: bytes, publish_time_ns: int) -> None:
        """Buffer or insert one serialized message."""

    def flush(self) -> None:
        """Hand everything written so far to the operating system."""

    def sync(self) -> None:
        """Make what :meth:`flush` handed over durable (called without the sink's lock)."""

    def close(self, metadata: BagMetadata | None = None) -> None:
        """Finish the file (summary, footer, metadata) and close it."""


def topic_spec(topic: str, msgtype: str, offered_qos: Sequence[OfferedQos] = ()) -> TopicSpec:
    """A topic with its message definition and type hash from the Jazzy typestore.

    Raises:
        RecorderError: The type is unknown to the typestore.
    """
    store = bagio.typestore()
    if msgtype not in store.types:
        msg = f"{topic}: message type {msgtype} is unknown to the ROS 2 Jazzy typestore"
        raise RecorderError(msg)
    definition, _ = store.generate_msgdef(msgtype, ros_version=2)
    return TopicSpec(topic, msgtype, definition, store.hash_rihs01(msgtype), tuple(offered_qos))


def reindex_command(bag: Path, *, out: TextIO, err: TextIO) -> int:
    """``mecanum_record --reindex BAG``: repair the bag, print what was recovered.

    Returns:
        The exit status: 0, or 1 (with one line on ``err``) when nothing is recoverable.
    """
    try:
        report = reindex(bag)
    except BagError as error:
        print(f"error: {error}", file=err)
        return 1
    total = sum(report.counts.values())
    print(f"{bag}: recovered {total} messages ({report.storage})", file=out)
    for topic, count in sorted(report.counts.items()):
        print(f"  {topic}: {count}", file=out)
    for path in report.rewritten:
        print(f"  rewrote {path.name} with its summary and footer", file=out)
    print(f"  wrote {report.metadata}", file=out)
    return 0
