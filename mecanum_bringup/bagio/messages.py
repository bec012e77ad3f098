"""Serialized messages of one topic as arrays, the Jazzy typestore, and the slow decoder.

:class:`RawMessages` holds every message of a topic in one buffer with offset arrays, so readers
and decoders work without one Python object per message.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import as_strided
from numpy.typing import NDArray
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from mecanum_bringup.errors import BagError

ODOMETRY_TYPE = "nav_msgs/msg/Odometry"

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
        source: Which reader produced it: ``"mcap-index"``, ``"sqlite3"``, ``"mcap-scan"``
            (an unclosed MCAP file read record by record) or ``"rosbags"`` (the public reader).
    """

    msgtype: str
    buffer: NDArray[np.uint8]
    starts: NDArray[np.int64]
    sizes: NDArray[np.int64]
    log_time_ns: NDArray[np.int64]
    source: str = "rosbags"

    def __len__(self) -> int:
        return int(self.starts.shape[0])

    def message(self, index: int) -> bytes:
        """The serialized bytes of message ``index``."""
        start = int(self.starts[index])
        return self.buffer[start : start + int(self.sizes[index])].tobytes()

    @classmethod
    def from_list(
        cls,
        msgtype: str,
        messages: Sequence[bytes],
        log_time_ns: Sequence[int] | NDArray[np.int64],
        *,
        source: str = "rosbags",
    ) -> RawMessages:
        """Pack a list of serialized messages (e.g. from the ``rosbags`` reader)."""
        sizes = np.fromiter((len(m) for m in messages), dtype=np.int64, count=len(messages))
        starts = np.zeros(len(messages), dtype=np.int64)
        if len(messages) > 1:
            starts[1:] = np.cumsum(sizes[:-1])
        buffer = np.frombuffer(b"".join(messages), dtype=np.uint8)
        times = np.asarray(log_time_ns, dtype=np.int64)
        return cls(msgtype, buffer, starts, sizes, times, source)


def merge(parts: Sequence[RawMessages], msgtype: str) -> RawMessages:
    """Messages of several files of one bag, in bag-timestamp order."""
    if len(parts) == 1:
        return parts[0]
    messages: list[bytes] = []
    times: list[int] = []
    for part in parts:
        messages.extend(part.message(i) for i in range(len(part)))
        times.extend(int(t) for t in part.log_time_ns)
    order = np.argsort(np.asarray(times, dtype=np.int64), kind="stable")
    source = parts[0].source if parts else "rosbags"
    return RawMessages.from_list(
        msgtype, [messages[i] for i in order], [times[i] for i in order], source=source
    )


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


def decode_strings(raw: RawMessages, *, store: Typestore | None = None) -> list[str]:
    """The ``data`` of ``std_msgs/msg/String`` messages (CDR read directly, no typestore).

    A string message is the 4-byte encapsulation header, a uint32 length (with the NUL) and the
    characters; any other layout goes through the ``rosbags`` deserializer.

    Raises:
        BagError: A message cannot be decoded.
    """
    out: list[str] = []
    for i in range(len(raw)):
        data = raw.message(i)
        length = int.from_bytes(data[4:8], "little") if len(data) >= 8 else -1
        plain = data[:2] == b"\x00\x01" and length >= 1 and 8 + length <= len(data)
        if plain and data[7 + length] == 0:
            out.append(data[8 : 7 + length].decode("utf-8", "replace"))
            continue
        ts = store or typestore()
        try:
            msg_obj: Any = ts.deserialize_cdr(data, raw.msgtype)
            out.append(str(msg_obj.data))
        except Exception as err:  # the deserializer raises several types
            msg = f"cannot decode {raw.msgtype} message {i}: {err}"
            raise BagError(msg) from err
    return out
