"""An MCAP writer for rosbag2 bags that a SIGKILL cannot spoil for more than a second.

It writes what rosbag2 Jazzy's MCAP storage plugin writes (``rosbag2_storage_mcap``'s
``mcap_storage.cpp`` with its default options: profile ``ros2``, uncompressed chunks without
chunk CRCs, schemas of encoding ``ros2msg``, channels of encoding ``cdr`` with the metadata
``offered_qos_profiles`` and ``topic_type_hash``, sequence 0, a ``rosbag2`` metadata record with
the serialized bag metadata at close, then the summary and footer).

What makes it crash-safe: schemas and channels go to the file at once, and the current chunk is
written out when it reaches ``chunk_size`` bytes **or** when :meth:`McapWriter.flush` is called
(the recorder calls it at least every half second). Each chunk is followed by its message
indexes and flushed to the operating system, so after a kill the file holds complete chunks up to
the last flush; :func:`mecanum_bringup.bagio.reindex.reindex` adds the summary and footer.
"""

from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

from mecanum_bringup.bagio import storage_mcap as fmt
from mecanum_bringup.bagio.metadata import BagMetadata, OfferedQos, serialize_qos_profiles

#: The MCAP C++ library's default chunk size (rosbag2's plugin keeps it).
DEFAULT_CHUNK_SIZE = 768 * 1024
PROFILE = "ros2"
LIBRARY = "mecanum_bringup mcap writer"


@dataclass(frozen=True)
class TopicSpec:
    """A topic as the bag records it.

    Attributes:
        name: Topic name.
        msgtype: Message type, e.g. ``nav_msgs/msg/Odometry``.
        message_definition: The full ``ros2msg`` definition text (with dependencies).
        type_hash: ``RIHS01_...`` type description hash.
        offered_qos_profiles: The publishers' QoS profiles.
        encoding: Schema encoding (``ros2msg``).
    """

    name: str
    msgtype: str
    message_definition: str
    type_hash: str
    offered_qos_profiles: tuple[OfferedQos, ...] = ()
    encoding: str = "ros2msg"


def _str(text: str) -> bytes:
    data = text.encode("utf-8")
    return struct.pack("<I", len(data)) + data


def _map(items: dict[str, str]) -> bytes:
    body = b"".join(_str(k) + _str(v) for k, v in sorted(items.items()))
    return struct.pack("<I", len(body)) + body


def record(opcode: int, content: bytes) -> bytes:
    """One MCAP record: opcode, uint64 length, content."""
    return struct.pack("<BQ", opcode, len(content)) + content


def schema_record(schema_id: int, name: str, encoding: str, data: bytes) -> bytes:
    """A Schema record."""
    content = struct.pack("<H", schema_id) + _str(name) + _str(encoding)
    return record(fmt.OP_SCHEMA, content + struct.pack("<I", len(data)) + data)


def channel_record(
    channel_id: int, schema_id: int, topic: str, encoding: str, metadata: dict[str, str]
) -> bytes:
    """A Channel record."""
    content = struct.pack("<HH", channel_id, schema_id) + _str(topic) + _str(encoding)
    return record(fmt.OP_CHANNEL, content + _map(metadata))


def channel_metadata(topic: TopicSpec) -> dict[str, str]:
    """What rosbag2's plugin puts in a channel's metadata."""
    return {
        "offered_qos_profiles": serialize_qos_profiles(topic.offered_qos_profiles),
        "topic_type_hash": topic.type_hash,
    }


class McapWriter:
    """Writes one ``.mcap`` file of a rosbag2 bag (not thread-safe: the caller locks).

    Args:
        path: File to create (must not exist).
        chunk_size: Chunk size that triggers writing a chunk, bytes.
        fsync: Also ``fsync`` on every :meth:`flush` (survives a power cut, not only a kill).

    Raises:
        OSError: The file cannot be created.
    """

    def __init__(
        self, path: Path, *, chunk_size: int = DEFAULT_CHUNK_SIZE, fsync: bool = True
    ) -> None:
        self.path = path
        self._file = path.open("xb")
        self._chunk_size = chunk_size
        self._fsync = fsync
        self._schemas: dict[str, int] = {}
        self._schema_records: list[bytes] = []
        self._channel_records: list[bytes] = []
        self._channel_counts: dict[int, int] = {}
        self._chunk = bytearray()
        self._chunk_index: dict[int, list[tuple[int, int]]] = {}
        self._chunk_start = self._chunk_end = 0
        self._chunk_indexes: list[bytes] = []
        self._message_start: int | None = None
        self._message_end = 0
        self._metadata_indexes: list[bytes] = []
        self._offset = 0
        self._closed = False
        self._emit(fmt.MAGIC + record(fmt.OP_HEADER, _str(PROFILE) + _str(LIBRARY)))
        self._file.flush()

    def _emit(self, data: bytes) -> None:
        self._file.write(data)
        self._offset += len(data)

    def add_channel(self, topic: TopicSpec) -> int:
        """Write the topic's schema (once per type) and channel; returns the channel id."""
        schema_id = self._schemas.get(topic.msgtype)
        if schema_id is None:
            schema_id = len(self._schemas) + 1
            self._schemas[topic.msgtype] = schema_id
            rec = schema_record(
                schema_id, topic.msgtype, topic.encoding, topic.message_definition.encode()
            )
            self._schema_records.append(rec)
            self._emit(rec)
        channel_id = len(self._channel_records) + 1
        rec = channel_record(channel_id, schema_id, topic.name, "cdr", channel_metadata(topic))
        self._channel_records.append(rec)
        self._channel_counts[channel_id] = 0
        self._emit(rec)
        self._file.flush()
        return channel_id

    def write(self, channel_id: int, log_time_ns: int, data: bytes, publish_time_ns: int) -> None:
        """Append one serialized message to the current chunk."""
        if not self._chunk_index:
            self._chunk_start = self._chunk_end = log_time_ns
        self._chunk_index.setdefault(channel_id, []).append((log_time_ns, len(self._chunk)))
        self._chunk += struct.pack(
            "<BQHIQQ", fmt.OP_MESSAGE, 22 + len(data), channel_id, 0, log_time_ns, publish_time_ns
        )
        self._chunk += data
        self._chunk_start = min(self._chunk_start, log_time_ns)
        self._chunk_end = max(self._chunk_end, log_time_ns)
        self._channel_counts[channel_id] += 1
        if len(self._chunk) >= self._chunk_size:
            self._write_chunk()

    def _write_chunk(self) -> None:
        if not self._chunk_index:
            return
        chunk_offset = self._offset
        records = bytes(self._chunk)
        content = (
            struct.pack("<QQQI", self._chunk_start, self._chunk_end, len(records), 0)
            + _str("")
            + struct.pack("<Q", len(records))
            + records
        )
        self._emit(record(fmt.OP_CHUNK, content))
        chunk_length = self._offset - chunk_offset
        index_start = self._offset
        index_offsets: dict[int, int] = {}
        for cid in sorted(self._chunk_index):
            entries = self._chunk_index[cid]
            index_offsets[cid] = self._offset
            body = b"".join(struct.pack("<QQ", t, o) for t, o in entries)
            self._emit(record(fmt.OP_MESSAGE_INDEX, struct.pack("<HI", cid, len(body)) + body))
        offsets = b"".join(struct.pack("<HQ", c, o) for c, o in sorted(index_offsets.items()))
        self._chunk_indexes.append(
            record(
                fmt.OP_CHUNK_INDEX,
                struct.pack("<QQQQ", self._chunk_start, self._chunk_end, chunk_offset, chunk_length)
                + struct.pack("<I", len(offsets))
                + offsets
                + struct.pack("<Q", self._offset - index_start)
                + _str("")
                + struct.pack("<QQ", len(records), len(records)),
            )
        )
        start = self._chunk_start
        self._message_start = (
            start if self._message_start is None else min(self._message_start, start)
        )
        self._message_end = max(self._message_end, self._chunk_end)
        self._chunk = bytearray()
        self._chunk_index = {}

    def flush(self) -> None:
        """Write the current chunk (if any) and hand everything to the operating system."""
        if self._closed:
            return
        self._write_chunk()
        self._file.flush()

    def sync(self) -> None:
        """``fsync`` what :meth:`flush` handed over (safe beside writes: no lock needed)."""
        if self._fsync and not self._closed:
            try:
                os.fsync(self._file.fileno())
            except (OSError, ValueError):  # closed meanwhile
                return

    def close(self, metadata: BagMetadata | None = None) -> None:
        """Write the last chunk, the ``rosbag2`` metadata record, the summary and the footer."""
        if self._closed:
            return
        self._write_chunk()
        if metadata is not None:
            at = self._offset
            rec = record(
                fmt.OP_METADATA,
                _str("rosbag2") + _map({"serialized_metadata": metadata.serialized()}),
            )
            self._emit(rec)
            self._metadata_indexes.append(
                record(0x0D, struct.pack("<QQ", at, len(rec)) + _str("rosbag2"))
            )
        self._emit(record(fmt.OP_DATA_END, struct.pack("<I", 0)))
        summary_start = self._offset
        groups: list[tuple[int, bytes]] = [
            (fmt.OP_SCHEMA, b"".join(self._schema_records)),
            (fmt.OP_CHANNEL, b"".join(self._channel_records)),
            (fmt.OP_STATISTICS, self._statistics()),
            (fmt.OP_CHUNK_INDEX, b"".join(self._chunk_indexes)),
            (0x0D, b"".join(self._metadata_indexes)),
        ]
        summary = bytearray()
        offsets = bytearray()
        for opcode, body in groups:
            if not body:
                continue
            offsets += record(
                0x0E, struct.pack("<BQQ", opcode, summary_start + len(summary), len(body))
            )
            summary += body
        summary_offset_start = summary_start + len(summary)
        tail = bytes(summary) + bytes(offsets)
        footer_head = struct.pack("<BQQQ", fmt.OP_FOOTER, 20, summary_start, summary_offset_start)
        crc = zlib.crc32(tail + footer_head)
        self._emit(tail + footer_head + struct.pack("<I", crc) + fmt.MAGIC)
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())
        self._file.close()
        self._closed = True

    def _statistics(self) -> bytes:
        counts = b"".join(struct.pack("<HQ", c, n) for c, n in sorted(self._channel_counts.items()))
        return record(
            fmt.OP_STATISTICS,
            struct.pack(
                "<QHIIIIQQ",
                sum(self._channel_counts.values()),
                len(self._schema_records),
                len(self._channel_records),
                0,
                len(self._metadata_indexes),
                len(self._chunk_indexes),
                self._message_start or 0,
                self._message_end,
            )
            + struct.pack("<I", len(counts))
            + counts,
        )

    def abort(self) -> None:
        """Close the file as it is (no summary): what a kill would leave."""
        if not self._closed:
            self._file.close()
            self._closed = True
