"""Fast, ROS-free reading of rosbag2 bags: raw messages in one buffer, vectorised CDR decoding.

Reading a bag one Python object per message costs a few microseconds per message in the reader
and about ten more in the deserializer. An hour at 100 Hz is 360 000 odometry messages, so this
module avoids both:

* :func:`read_raw` collects every message of one topic as ``(buffer, starts, sizes, log times)``
  arrays. For MCAP files it reads the chunk message indexes (arrays of offsets) and slices the
  memory-mapped file without a per-message loop; for sqlite3 it runs one query. Anything else
  goes through the ``rosbags`` reader.
* :func:`decode_odometry` decodes ``nav_msgs/msg/Odometry`` from those arrays with numpy. The
  CDR layout of an Odometry message depends only on the lengths of its two frame-id strings; the
  offsets are computed from a message with the most common string lengths, and each message is
  checked (size, encapsulation, both string lengths) before its fields are sliced out. A message
  whose layout differs is decoded by the ``rosbags`` deserializer instead, so the result is always
  the same as the deserializer's.

The bag is opened with ``rosbags`` first, so its checks of metadata, footers and indexes apply;
its errors become one-line :class:`~mecanum_bringup.errors.BagError` messages.
"""

from __future__ import annotations

import mmap
import sqlite3
import struct
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import as_strided
from numpy.typing import NDArray
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from mecanum_bringup.errors import BagError

ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
_CDR_LE = b"\x00\x01"  # encapsulation kind of little-endian plain CDR (what ROS 2 writes)
_ODOM_BODY_BYTES = 680  # pose (7 + 36 doubles) + twist (6 + 36 doubles) after the strings

_TYPESTORE: Typestore | None = None


def typestore() -> Typestore:
    """The ROS 2 Jazzy typestore of ``rosbags`` (built once; used to read and write bags)."""
    global _TYPESTORE  # noqa: PLW0603 (a cache of an immutable, costly object)
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag.

    Attributes:
        name: Topic name.
        msgtype: Message type, e.g. ``nav_msgs/msg/Odometry``.
        count: Number of messages.
    """

    name: str
    msgtype: str
    count: int


@dataclass(frozen=True)
class RawMessages:
    """The serialized messages of one topic, in bag-timestamp order, without per-message objects.

    Message ``i`` is ``buffer[starts[i] : starts[i] + sizes[i]]``.

    Attributes:
        msgtype: Message type of the topic.
        buffer: Bytes holding every message, shape (B,), uint8 (often the memory-mapped file).
        starts: Offset of each message in ``buffer``, shape (N,), int64.
        sizes: Size of each message in bytes, shape (N,), int64.
        log_time_ns: Bag timestamp of each message, shape (N,), int64, ns.
    """

    msgtype: str
    buffer: NDArray[np.uint8]
    starts: NDArray[np.int64]
    sizes: NDArray[np.int64]
    log_time_ns: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.starts.shape[0])

    def message(self, index: int) -> bytes:
        """The serialized bytes of message ``index``."""
        start = int(self.starts[index])
        return self.buffer[start : start + int(self.sizes[index])].tobytes()

    @classmethod
    def from_list(
        cls, msgtype: str, messages: Sequence[bytes], log_time_ns: Sequence[int] | NDArray[np.int64]
    ) -> RawMessages:
        """Pack a list of serialized messages (e.g. from the ``rosbags`` reader)."""
        sizes = np.fromiter((len(m) for m in messages), dtype=np.int64, count=len(messages))
        starts = np.zeros(len(messages), dtype=np.int64)
        if len(messages) > 1:
            starts[1:] = np.cumsum(sizes[:-1])
        buffer = np.frombuffer(b"".join(messages), dtype=np.uint8)
        return cls(msgtype, buffer, starts, sizes, np.asarray(log_time_ns, dtype=np.int64))


@dataclass(frozen=True)
class OdometryArrays:
    """Decoded ``nav_msgs/Odometry`` messages (covariances are not decoded).

    Attributes:
        stamp_ns: ``header.stamp`` of each message, shape (N,), int64, ns.
        log_time_ns: Bag timestamp of each message, shape (N,), int64, ns.
        position: ``pose.pose.position`` (x, y, z), shape (N, 3), m.
        orientation_xyzw: ``pose.pose.orientation`` (x, y, z, w), shape (N, 4).
        linear: ``twist.twist.linear`` (x, y, z), shape (N, 3), m/s, in ``child_frame_id``.
        angular: ``twist.twist.angular`` (x, y, z), shape (N, 3), rad/s.
        frame_id: ``header.frame_id`` of the common layout ("" when there are no messages).
        child_frame_id: ``child_frame_id`` of the common layout.
        fallback_count: Messages decoded by the ``rosbags`` deserializer (layout differed).
    """

    stamp_ns: NDArray[np.int64]
    log_time_ns: NDArray[np.int64]
    position: NDArray[np.float64]
    orientation_xyzw: NDArray[np.float64]
    linear: NDArray[np.float64]
    angular: NDArray[np.float64]
    frame_id: str
    child_frame_id: str
    fallback_count: int

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])

    @property
    def yaw_rad(self) -> NDArray[np.float64]:
        """Heading (rotation about z) of each orientation, shape (N,), rad in (-pi, pi]."""
        x, y, z, w = self.orientation_xyzw.T
        yaw: NDArray[np.float64] = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return yaw


# --- opening bags ---------------------------------------------------------------------------


@contextmanager
def open_bag(path: Path | str) -> Iterator[Reader]:
    """Open a rosbag2 directory (or a bare ``.mcap`` / ``.db3`` file) for reading.

    Raises:
        BagError: The path does not exist, is not a bag, or is truncated or corrupt (the
            message names the problem; callers add the path).
    """
    path = Path(path)
    if not path.exists():
        msg = "no such bag"
        raise BagError(msg)
    try:
        reader = Reader(path)
        reader.open()
    except BagError:
        raise
    except Exception as err:  # rosbags raises several types for damaged files
        msg = f"cannot open bag ({_describe_open_error(err)})"
        raise BagError(msg) from err
    try:
        yield reader
    finally:
        with suppress(Exception):
            reader.close()


def _describe_open_error(err: Exception) -> str:
    # One line: a CLI prints this as its one error line (YAML errors span several lines).
    text = " ".join(str(err).split()) or type(err).__name__
    if "end magic" in text or "footer" in text.lower():
        return f"truncated or corrupt MCAP file: {text}"
    if isinstance(err, FileNotFoundError):
        return f"not a rosbag2 bag: {text}"
    return text


def list_topics(reader: Reader) -> dict[str, TopicInfo]:
    """Topics of an open bag, by name (a topic with several connections is summed)."""
    topics: dict[str, TopicInfo] = {}
    for conn in reader.connections:
        old = topics.get(conn.topic)
        count = conn.msgcount + (old.count if old else 0)
        topics[conn.topic] = TopicInfo(conn.topic, conn.msgtype, count)
    return topics


# --- raw messages -----------------------------------------------------------------------------


def read_raw(reader: Reader, topic: str) -> RawMessages:
    """Every serialized message of ``topic``, in bag-timestamp order.

    Uses the MCAP chunk indexes or one sqlite3 query where it can, else the ``rosbags`` reader.

    Raises:
        BagError: The topic is not in the bag, or the bag's data is damaged.
    """
    connections = [c for c in reader.connections if c.topic == topic]
    if not connections:
        msg = f"no topic {topic}"
        raise BagError(msg)
    msgtype = connections[0].msgtype
    try:
        # Per-message compression: only the rosbags reader decompresses each message.
        storages = [] if reader.compression_mode == "message" else _storages(reader)
        parts = [_read_storage(s, topic, msgtype) for s in storages] if storages else []
        if not parts or any(p is None for p in parts):
            return _read_with_rosbags(reader, connections, msgtype)
        return _merge([p for p in parts if p is not None], msgtype)
    except (OSError, ValueError, IndexError, struct.error, sqlite3.Error) as err:
        msg = f"cannot read {topic} ({err})"
        raise BagError(msg) from err


def _storages(reader: Reader) -> list[Any]:
    storage = reader.storage
    inner = getattr(storage, "storages", None)  # a rosbag2 directory: one storage per file
    return list(inner) if inner is not None else [storage]


def _read_storage(storage: Any, topic: str, msgtype: str) -> RawMessages | None:
    kind = type(storage).__name__
    if kind == "McapReader" and getattr(storage, "chunks", None):
        return _read_mcap(storage, topic, msgtype)
    if kind == "Sqlite3Reader":
        return _read_sqlite3(Path(storage.path), topic, msgtype)
    return None


def _read_sqlite3(path: Path, topic: str, msgtype: str) -> RawMessages:
    uri = f"file:{path}?mode=ro&immutable=1"
    with sqlite3.connect(uri, uri=True) as db:
        # Rows in insertion order (no sort in SQL: the timestamp index would not help).
        rows = db.execute(
            "SELECT timestamp, data FROM messages"
            " WHERE topic_id IN (SELECT id FROM topics WHERE name = ?) ORDER BY id",
            (topic,),
        ).fetchall()
    times = np.fromiter((r[0] for r in rows), dtype=np.int64, count=len(rows))
    order = np.argsort(times, kind="stable")
    if np.all(order == np.arange(order.size)):
        return RawMessages.from_list(msgtype, [r[1] for r in rows], times)
    return RawMessages.from_list(msgtype, [rows[i][1] for i in order], times[order])


def _read_mcap(storage: Any, topic: str, msgtype: str) -> RawMessages | None:
    """Slice one topic out of an indexed MCAP file (None: not indexed the way we need)."""
    channel_ids = [cid for cid, ch in storage.channels.items() if ch.topic == topic]
    if not channel_ids:
        return RawMessages.from_list(msgtype, [], [])
    with Path(storage.path).open("rb") as file:
        file_map = mmap.mmap(file.fileno(), 0, access=mmap.ACCESS_READ)
    file_bytes = np.frombuffer(file_map, dtype=np.uint8)
    segments: list[_Segment] = []
    for chunk in storage.chunks:
        wanted = [cid for cid in channel_ids if cid in chunk.message_index_offsets]
        if not wanted:
            if any(chunk.channel_count.get(cid, 0) for cid in channel_ids):
                return None  # messages of the topic without an index: let rosbags scan
            continue
        records_start = chunk.chunk_start_offset + 9 + 40 + len(chunk.compression)
        if chunk.compression:
            from rosbags.rosbag2.storage_mcap import decompress  # noqa: PLC0415 (rare path)

            crc = struct.unpack_from("<I", file_map, chunk.chunk_start_offset + 9 + 24)[0]
            compressed = file_map[records_start : records_start + chunk.compressed_size]
            data = np.frombuffer(
                decompress(compressed, chunk.compression, chunk.uncompressed_size, crc),
                dtype=np.uint8,
            )
            base = 0
        else:
            data = file_bytes
            base = records_start
        for cid in wanted:
            offsets, times = _message_index(file_map, chunk.message_index_offsets[cid], cid)
            positions = base + offsets
            _check_records(data, positions, cid, storage.path)
            sizes = gather_bytes(data, positions + 1, 8).view("<u8")[:, 0].astype(np.int64) - 22
            segments.append(_Segment(data, positions + 31, sizes, times))
    return _assemble(segments, msgtype)


@dataclass(frozen=True)
class _Segment:
    buffer: NDArray[np.uint8]
    starts: NDArray[np.int64]
    sizes: NDArray[np.int64]
    times: NDArray[np.int64]


def _assemble(segments: list[_Segment], msgtype: str) -> RawMessages:
    if not segments:
        return RawMessages.from_list(msgtype, [], [])
    buffers = {id(s.buffer): s.buffer for s in segments}
    if len(buffers) == 1:
        buffer = segments[0].buffer
        starts = np.concatenate([s.starts for s in segments])
    else:  # compressed chunks: one buffer per chunk, join them
        offsets: dict[int, int] = {}
        total = 0
        for key, buf in buffers.items():
            offsets[key] = total
            total += int(buf.shape[0])
        buffer = np.concatenate(list(buffers.values()))
        starts = np.concatenate([s.starts + offsets[id(s.buffer)] for s in segments])
    sizes = np.concatenate([s.sizes for s in segments])
    times = np.concatenate([s.times for s in segments])
    order = np.argsort(times, kind="stable")
    return RawMessages(msgtype, buffer, starts[order], sizes[order], times[order])


def _message_index(
    file_map: mmap.mmap, offset: int, channel_id: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Offsets (into the chunk's records) and log times of one channel's messages in a chunk."""
    opcode = file_map[offset]
    record_cid, records_len = struct.unpack_from("<HI", file_map, offset + 9)
    if opcode != 0x07 or record_cid != channel_id or records_len % 16:
        msg = f"bad MCAP message index at byte {offset}"
        raise ValueError(msg)
    pairs = np.frombuffer(file_map, dtype="<u8", count=records_len // 8, offset=offset + 15)
    pairs = pairs.reshape(-1, 2)
    return pairs[:, 1].astype(np.int64), pairs[:, 0].astype(np.int64)


def gather_bytes(
    buffer: NDArray[np.uint8], positions: NDArray[np.int64], width: int
) -> NDArray[np.uint8]:
    """The ``width`` bytes at each position, one row each: shape (N, width), contiguous.

    The buffer is seen through a zero-copy sliding-window view (row i = bytes i .. i+width), so
    the gather copies whole rows (a ``memcpy`` each) instead of indexing single bytes or
    unaligned words, which numpy does an element at a time. The rows can then be viewed as
    little-endian words (``.view("<f8")``).

    Raises:
        IndexError: A window reaches past the end of the buffer.
    """
    usable = buffer.shape[0] - width + 1
    if positions.size and (int(positions.min()) < 0 or int(positions.max()) >= usable):
        msg = f"byte window of {width} outside a buffer of {buffer.shape[0]} bytes"
        raise IndexError(msg)
    windows = as_strided(buffer, shape=(max(usable, 0), width), strides=(1, 1), writeable=False)
    rows: NDArray[np.uint8] = windows[positions]
    return rows


def _check_records(
    data: NDArray[np.uint8], positions: NDArray[np.int64], channel_id: int, path: object
) -> None:
    head = gather_bytes(data, positions, 31)  # opcode, length, channel, sequence, times
    cids = np.ascontiguousarray(head[:, 9:11]).view("<u2")[:, 0]
    if np.any(head[:, 0] != 0x05) or np.any(cids != channel_id):
        msg = f"MCAP message index does not match the records of {path}"
        raise ValueError(msg)


def _merge(parts: list[RawMessages], msgtype: str) -> RawMessages:
    if len(parts) == 1:
        return parts[0]
    messages: list[bytes] = []
    times: list[int] = []
    for part in parts:
        messages.extend(part.message(i) for i in range(len(part)))
        times.extend(int(t) for t in part.log_time_ns)
    order = np.argsort(np.asarray(times, dtype=np.int64), kind="stable")
    return RawMessages.from_list(msgtype, [messages[i] for i in order], [times[i] for i in order])


def _read_with_rosbags(reader: Reader, connections: list[Any], msgtype: str) -> RawMessages:
    messages: list[bytes] = []
    times: list[int] = []
    for _, timestamp, data in reader.messages(connections=connections):
        messages.append(bytes(data))
        times.append(timestamp)
    return RawMessages.from_list(msgtype, messages, times)


# --- the fixed CDR layout of nav_msgs/Odometry ---------------------------------------------


@dataclass(frozen=True)
class OdometryLayout:
    """Byte offsets of the fields of a serialized Odometry (counted from the CDR header).

    The layout is fixed once the lengths of ``header.frame_id`` and ``child_frame_id`` are
    known (each CDR string is a uint32 length, including the NUL, then the characters).

    Attributes:
        frame_len_offset: Offset of the frame_id length field.
        child_len_offset: Offset of the child_frame_id length field.
        frame_len: Value of the frame_id length field (characters + 1).
        child_len: Value of the child_frame_id length field.
        pose_offset: Offset of ``pose.pose.position.x`` (7 doubles: position, orientation).
        twist_offset: Offset of ``twist.twist.linear.x`` (6 doubles: linear, angular).
        size: Total size of the message in bytes.
    """

    frame_len_offset: int
    child_len_offset: int
    frame_len: int
    child_len: int
    pose_offset: int
    twist_offset: int
    size: int

    @classmethod
    def for_strings(cls, frame_len: int, child_len: int) -> OdometryLayout:
        """The layout for string length fields ``frame_len`` and ``child_len`` (with NULs)."""
        # CDR aligns relative to the end of the 4-byte encapsulation header.
        body = 8 + 4 + frame_len  # stamp (sec, nanosec), length, characters
        body = (body + 3) & ~3
        child_len_offset = 4 + body
        body += 4 + child_len
        body = (body + 7) & ~7
        pose = 4 + body
        return cls(16 - 4, child_len_offset, frame_len, child_len, pose, pose + 344, pose + 680)

    @classmethod
    def from_message(cls, data: bytes) -> OdometryLayout | None:
        """The layout of one serialized message, or None if it is not plain little-endian CDR."""
        if len(data) < 20 or data[:2] != _CDR_LE:
            return None
        (frame_len,) = struct.unpack_from("<I", data, 12)
        child_at = cls.for_strings(frame_len, 0).child_len_offset
        if child_at + 4 > len(data):
            return None
        (child_len,) = struct.unpack_from("<I", data, child_at)
        layout = cls.for_strings(frame_len, child_len)
        return layout if layout.size == len(data) else None


def decode_odometry(raw: RawMessages, *, store: Typestore | None = None) -> OdometryArrays:
    """Decode Odometry messages with numpy slicing (the deserializer only for odd messages).

    Args:
        raw: Messages of an Odometry topic.
        store: Typestore for the fallback deserializer (default: Jazzy).

    Returns:
        The decoded fields, one row per message, in the order of ``raw``.

    Raises:
        BagError: The topic is not ``nav_msgs/msg/Odometry`` or a message cannot be decoded.
    """
    if raw.msgtype != ODOMETRY_TYPE:
        msg = f"expected {ODOMETRY_TYPE}, the topic has {raw.msgtype}"
        raise BagError(msg)
    n = len(raw)
    stamp_ns = np.zeros(n, dtype=np.int64)
    position = np.zeros((n, 3))
    orientation = np.zeros((n, 4))
    linear = np.zeros((n, 3))
    angular = np.zeros((n, 3))
    frame_id = child_frame_id = ""
    ok = np.zeros(n, dtype=bool)
    layout: OdometryLayout | None = None
    if n:
        template = raw.message(_most_common_layout(raw))
        layout = OdometryLayout.from_message(template)
        if layout is not None:
            frame_id = template[16 : 16 + layout.frame_len - 1].decode("utf-8", "replace")
            at = layout.child_len_offset + 4
            child_frame_id = template[at : at + layout.child_len - 1].decode("utf-8", "replace")
            _decode_blocks(
                raw,
                layout,
                ok=ok,
                stamp_ns=stamp_ns,
                position=position,
                orientation=orientation,
                linear=linear,
                angular=angular,
            )
    bad = np.flatnonzero(~ok)
    if bad.size:
        deserialize = (store or typestore()).deserialize_cdr
        for i in bad:
            try:
                m: Any = deserialize(raw.message(int(i)), ODOMETRY_TYPE)
            except Exception as err:  # the deserializer raises several types
                msg = f"cannot decode Odometry message {int(i)}: {err}"
                raise BagError(msg) from err
            stamp_ns[i] = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            p, q, v = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
            position[i] = (p.x, p.y, p.z)
            orientation[i] = (q.x, q.y, q.z, q.w)
            linear[i] = (v.linear.x, v.linear.y, v.linear.z)
            angular[i] = (v.angular.x, v.angular.y, v.angular.z)
            if layout is None and i == 0:
                frame_id, child_frame_id = m.header.frame_id, m.child_frame_id
    return OdometryArrays(
        stamp_ns=stamp_ns,
        log_time_ns=raw.log_time_ns.copy(),
        position=position,
        orientation_xyzw=orientation,
        linear=linear,
        angular=angular,
        frame_id=frame_id,
        child_frame_id=child_frame_id,
        fallback_count=int(bad.size),
    )


def _mode(values: NDArray[Any]) -> Any:
    uniques, counts = np.unique(values, return_counts=True)
    return uniques[np.argmax(counts)]


def _most_common_layout(raw: RawMessages) -> int:
    """Index of a message with the most common pair of frame-id lengths (the template)."""
    rows = np.flatnonzero(raw.sizes >= 20)
    if rows.size == 0:
        return 0
    frame_len = gather_bytes(raw.buffer, raw.starts[rows], 16).view("<u4")[:, 3]
    common_frame_len = int(_mode(frame_len))
    child_at = OdometryLayout.for_strings(common_frame_len, 0).child_len_offset
    rows = rows[(frame_len == common_frame_len) & (raw.sizes[rows] >= child_at + 4)]
    if rows.size == 0:
        return 0
    child_len = gather_bytes(raw.buffer, raw.starts[rows] + child_at, 4).view("<u4")[:, 0]
    return int(rows[np.flatnonzero(child_len == _mode(child_len))[0]])


def _decode_blocks(
    raw: RawMessages,
    layout: OdometryLayout,
    *,
    ok: NDArray[np.bool_],
    stamp_ns: NDArray[np.int64],
    position: NDArray[np.float64],
    orientation: NDArray[np.float64],
    linear: NDArray[np.float64],
    angular: NDArray[np.float64],
) -> None:
    """Slice the fields of every message whose layout equals ``layout`` (rows set in ``ok``)."""
    rows = np.flatnonzero(raw.sizes == layout.size)
    starts = raw.starts[rows]
    # 4-byte words at offsets 0 (encapsulation), 4 (sec), 8 (nanosec), 12 (frame_id length).
    head = gather_bytes(raw.buffer, starts, 16).view("<u4")
    child_len = gather_bytes(raw.buffer, starts + layout.child_len_offset, 4).view("<u4")[:, 0]
    good = (
        ((head[:, 0] & 0xFFFF) == int.from_bytes(_CDR_LE, "little"))
        & (head[:, 3] == layout.frame_len)
        & (child_len == layout.child_len)
    )
    if not np.all(good):
        rows, starts, head = rows[good], starts[good], head[good]
    ok[rows] = True
    stamp_ns[rows] = head[:, 1].view("<i4").astype(np.int64) * 1_000_000_000 + head[:, 2]
    pose = gather_bytes(raw.buffer, starts + layout.pose_offset, 56).view("<f8")
    twist = gather_bytes(raw.buffer, starts + layout.twist_offset, 48).view("<f8")
    position[rows] = pose[:, 0:3]
    orientation[rows] = pose[:, 3:7]
    linear[rows] = twist[:, 0:3]
    angular[rows] = twist[:, 3:6]


def encode_odometry(
    *,
    stamp_ns: NDArray[np.int64],
    position: NDArray[np.float64],
    orientation_xyzw: NDArray[np.float64],
    linear: NDArray[np.float64],
    angular: NDArray[np.float64],
    frame_id: str = "odom",
    child_frame_id: str = "base_link",
    store: Typestore | None = None,
) -> NDArray[np.uint8]:
    """Serialize many Odometry messages at once (zero covariances).

    One message is serialized by ``rosbags`` as a template; the numbers of every message are
    then written into copies of it with numpy. Used to generate large test and benchmark bags.

    Args:
        stamp_ns: Header stamps, shape (N,), ns.
        position: Positions, shape (N, 3), m.
        orientation_xyzw: Quaternions, shape (N, 4).
        linear: Linear twist, shape (N, 3), m/s.
        angular: Angular twist, shape (N, 3), rad/s.
        frame_id: ``header.frame_id`` of every message.
        child_frame_id: ``child_frame_id`` of every message.
        store: Typestore (default: Jazzy).

    Returns:
        Serialized messages, shape (N, size), uint8; row i is message i.
    """
    ts = store or typestore()
    t = ts.types
    template = t[ODOMETRY_TYPE](
        header=t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=frame_id
        ),
        child_frame_id=child_frame_id,
        pose=t["geometry_msgs/msg/PoseWithCovariance"](
            pose=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
            covariance=np.zeros(36),
        ),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t["geometry_msgs/msg/Twist"](
                linear=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            ),
            covariance=np.zeros(36),
        ),
    )
    first = bytes(ts.serialize_cdr(template, ODOMETRY_TYPE))
    layout = OdometryLayout.from_message(first)
    if layout is None:  # pragma: no cover (rosbags always writes little-endian CDR)
        msg = "unexpected CDR layout of a serialized Odometry"
        raise BagError(msg)
    n = int(np.asarray(stamp_ns).shape[0])
    out = np.tile(np.frombuffer(first, dtype=np.uint8), (n, 1))
    stamps = np.asarray(stamp_ns, dtype=np.int64)
    sec_nsec = np.stack([stamps // 1_000_000_000, stamps % 1_000_000_000], axis=1)
    out[:, 4:12] = sec_nsec.astype("<u4").view(np.uint8).reshape(n, 8)
    pose = np.hstack([position, orientation_xyzw]).astype("<f8")
    out[:, layout.pose_offset : layout.pose_offset + 56] = pose.view(np.uint8).reshape(n, 56)
    twist = np.hstack([linear, angular]).astype("<f8")
    out[:, layout.twist_offset : layout.twist_offset + 48] = twist.view(np.uint8).reshape(n, 48)
    return out


# --- the slow path for everything else -------------------------------------------------------


def deserialize_all(raw: RawMessages, *, store: Typestore | None = None) -> list[Any]:
    """Deserialize every message with ``rosbags`` (for small topics: status, commands).

    Raises:
        BagError: A message cannot be decoded or its type is unknown to the typestore.
    """
    ts = store or typestore()
    if raw.msgtype not in ts.types:
        msg = f"message type {raw.msgtype} is unknown to the ROS 2 Jazzy typestore"
        raise BagError(msg)
    out = []
    for i in range(len(raw)):
        try:
            out.append(ts.deserialize_cdr(raw.message(i), raw.msgtype))
        except Exception as err:  # the deserializer raises several types
            msg = f"cannot decode {raw.msgtype} message {i}: {err}"
            raise BagError(msg) from err
    return out
