"""The MCAP storage of rosbag2, read with this module's own record parser.

Two ways in:

* :func:`read_summary` + :func:`read_topic`: a closed file. The footer points at the summary;
  its chunk indexes point at each chunk's message indexes (arrays of offsets), and the
  messages are sliced out of the memory-mapped file without a per-message loop.
* :func:`scan`: a file that was never closed (a killed recorder: no summary, no footer, maybe a
  cut last chunk). The records are read one after another from the start; every complete
  message up to the first damaged or missing byte is kept.

Record layouts are those of the MCAP specification (https://mcap.dev/spec): an opcode byte, a
uint64 length, then the fields, little-endian.
"""

from __future__ import annotations

import mmap
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mecanum_bringup.bagio.messages import RawMessages, gather_bytes

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_DATA_END = 0x0F
_FOOTER_BYTES = 1 + 8 + 20  # opcode, length, summary_start, summary_offset_start, crc


class McapFormatError(ValueError):
    """The bytes are not MCAP records as the specification lays them out."""


class UnsupportedMcap(Exception):  # noqa: N818 (a signal to take the slow path, not an error)
    """The file is valid MCAP that this fast reader does not handle (the caller falls back)."""


@dataclass(frozen=True)
class Schema:
    """An MCAP schema record."""

    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class Channel:
    """An MCAP channel record."""

    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass(frozen=True)
class ChunkIndex:
    """An MCAP chunk index record."""

    message_start_time: int
    message_end_time: int
    chunk_start_offset: int
    chunk_length: int
    message_index_offsets: dict[int, int]
    message_index_length: int
    compression: str
    compressed_size: int
    uncompressed_size: int


@dataclass
class Summary:
    """What a closed file's summary section says (or a scan found)."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    chunk_indexes: list[ChunkIndex] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)


class _Cursor:
    """Little-endian field reader over a bytes-like object."""

    def __init__(
        self, data: bytes | mmap.mmap | memoryview, at: int = 0, end: int | None = None
    ) -> None:
        self.data = data
        self.at = at
        self.end = len(data) if end is None else end

    def _take(self, fmt: str) -> int:
        size = struct.calcsize(fmt)
        if self.at + size > self.end:
            msg = f"record field at byte {self.at} runs past its record"
            raise McapFormatError(msg)
        (value,) = struct.unpack_from(fmt, self.data, self.at)
        self.at += size
        return int(value)

    def u8(self) -> int:
        return self._take("<B")

    def u16(self) -> int:
        return self._take("<H")

    def u32(self) -> int:
        return self._take("<I")

    def u64(self) -> int:
        return self._take("<Q")

    def raw(self, size: int) -> bytes:
        if size < 0 or self.at + size > self.end:
            msg = f"record field of {size} bytes at byte {self.at} runs past its record"
            raise McapFormatError(msg)
        out = bytes(self.data[self.at : self.at + size])
        self.at += size
        return out

    def string(self) -> str:
        return self.raw(self.u32()).decode("utf-8")

    def bytes32(self) -> bytes:
        return self.raw(self.u32())

    def string_map(self) -> dict[str, str]:
        end = self.at + 4 + self.u32()
        out: dict[str, str] = {}
        while self.at < end:
            key = self.string()
            out[key] = self.string()
        return out


def parse_schema(c: _Cursor) -> Schema:
    """A schema record's fields."""
    return Schema(c.u16(), c.string(), c.string(), c.bytes32())


def parse_channel(c: _Cursor) -> Channel:
    """A channel record's fields."""
    return Channel(c.u16(), c.u16(), c.string(), c.string(), c.string_map())


def _parse_chunk_index(c: _Cursor) -> ChunkIndex:
    start, end, offset, length = c.u64(), c.u64(), c.u64(), c.u64()
    map_end = c.at + 4 + c.u32()
    offsets: dict[int, int] = {}
    while c.at < map_end:
        cid = c.u16()
        offsets[cid] = c.u64()
    return ChunkIndex(start, end, offset, length, offsets, c.u64(), c.string(), c.u64(), c.u64())


def records(
    data: bytes | mmap.mmap | memoryview, start: int, end: int
) -> Iterator[tuple[int, int, int]]:
    """``(opcode, content start, content end)`` of each complete record in ``data[start:end]``.

    Stops at the first record whose length runs past ``end`` (a cut file).
    """
    at = start
    while at + 9 <= end:
        opcode = data[at]
        (length,) = struct.unpack_from("<Q", data, at + 1)
        content = at + 9
        if content + length > end:
            return
        yield opcode, content, content + length
        at = content + length


def read_summary(file_map: mmap.mmap) -> Summary:
    """The summary section of a closed file.

    Raises:
        McapFormatError: No footer, or a summary that does not parse.
        UnsupportedMcap: A footer without a summary (nothing to index with).
    """
    size = len(file_map)
    footer_at = size - len(MAGIC) - _FOOTER_BYTES
    if (
        size < 2 * len(MAGIC) + _FOOTER_BYTES
        or file_map[:8] != MAGIC
        or file_map[size - 8 :] != MAGIC
        or file_map[footer_at] != OP_FOOTER
    ):
        msg = "no MCAP footer (the file was not closed or is cut)"
        raise McapFormatError(msg)
    summary_start, _, _ = struct.unpack_from("<QQI", file_map, footer_at + 9)
    if summary_start == 0:
        msg = "MCAP file without a summary section"
        raise UnsupportedMcap(msg)
    summary = Summary()
    for opcode, start, end in records(file_map, summary_start, footer_at):
        cursor = _Cursor(file_map, start, end)
        if opcode == OP_SCHEMA:
            schema = parse_schema(cursor)
            summary.schemas[schema.id] = schema
        elif opcode == OP_CHANNEL:
            channel = parse_channel(cursor)
            summary.channels[channel.id] = channel
        elif opcode == OP_CHUNK_INDEX:
            summary.chunk_indexes.append(_parse_chunk_index(cursor))
    return summary


def map_file(path: Path) -> mmap.mmap:
    """The whole file, memory-mapped read-only."""
    with path.open("rb") as file:
        return mmap.mmap(file.fileno(), 0, access=mmap.ACCESS_READ)


def decompress(data: bytes, compression: str, size: int) -> bytes:
    """Chunk records uncompressed (``zstd`` or ``lz4`` frames, as MCAP writers produce).

    Raises:
        UnsupportedMcap: Another compression, or its library is not installed.
    """
    if compression == "zstd":
        try:
            import zstandard  # noqa: PLC0415 (only for compressed bags)
        except ImportError as err:
            raise UnsupportedMcap(str(err)) from err
        return bytes(zstandard.ZstdDecompressor().decompress(data, max_output_size=size))
    if compression == "lz4":
        try:
            import lz4.frame  # noqa: PLC0415
        except ImportError as err:
            raise UnsupportedMcap(str(err)) from err
        return bytes(lz4.frame.decompress(data))
    msg = f"MCAP chunk compression {compression!r}"
    raise UnsupportedMcap(msg)


@dataclass(frozen=True)
class _Segment:
    buffer: NDArray[np.uint8]
    starts: NDArray[np.int64]
    sizes: NDArray[np.int64]
    times: NDArray[np.int64]


def read_topic(path: Path, topic: str, msgtype: str) -> RawMessages:
    """Slice one topic out of a closed, chunked and indexed MCAP file.

    Raises:
        McapFormatError: The file's records or indexes are damaged.
        UnsupportedMcap: The file is valid but not chunked and indexed (or an unknown
            compression): the caller reads it another way.
    """
    file_map = map_file(path)
    summary = read_summary(file_map)
    channel_ids = [cid for cid, ch in summary.channels.items() if ch.topic == topic]
    if not channel_ids:
        return RawMessages.from_list(msgtype, [], [], source="mcap-index")
    if not summary.chunk_indexes:
        msg = "MCAP file without chunk indexes"
        raise UnsupportedMcap(msg)
    file_bytes = np.frombuffer(file_map, dtype=np.uint8)
    segments: list[_Segment] = []
    for chunk in summary.chunk_indexes:
        wanted = [cid for cid in channel_ids if cid in chunk.message_index_offsets]
        if not wanted:
            continue
        records_start = chunk.chunk_start_offset + 9 + 40 + len(chunk.compression)
        if chunk.compression:
            compressed = file_map[records_start : records_start + chunk.compressed_size]
            data = np.frombuffer(
                decompress(compressed, chunk.compression, chunk.uncompressed_size),
                dtype=np.uint8,
            )
            base = 0
        else:
            data = file_bytes
            base = records_start
        for cid in wanted:
            offsets, times = _message_index(file_map, chunk.message_index_offsets[cid], cid)
            positions = base + offsets
            _check_records(data, positions, cid, path)
            sizes = gather_bytes(data, positions + 1, 8).view("<u8")[:, 0].astype(np.int64) - 22
            segments.append(_Segment(data, positions + 31, sizes, times))
    return _assemble(segments, msgtype)


def _assemble(segments: list[_Segment], msgtype: str) -> RawMessages:
    if not segments:
        return RawMessages.from_list(msgtype, [], [], source="mcap-index")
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
    return RawMessages(msgtype, buffer, starts[order], sizes[order], times[order], "mcap-index")


def _message_index(
    file_map: mmap.mmap, offset: int, channel_id: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Offsets (into the chunk's records) and log times of one channel's messages in a chunk."""
    if offset + 15 > len(file_map):
        msg = f"MCAP message index at byte {offset} is past the end of the file"
        raise McapFormatError(msg)
    opcode = file_map[offset]
    record_cid, records_len = struct.unpack_from("<HI", file_map, offset + 9)
    if opcode != OP_MESSAGE_INDEX or record_cid != channel_id or records_len % 16:
        msg = f"bad MCAP message index at byte {offset}"
        raise McapFormatError(msg)
    if offset + 15 + records_len > len(file_map):
        msg = f"MCAP message index at byte {offset} runs past the end of the file"
        raise McapFormatError(msg)
    pairs = np.frombuffer(file_map, dtype="<u8", count=records_len // 8, offset=offset + 15)
    pairs = pairs.reshape(-1, 2)
    return pairs[:, 1].astype(np.int64), pairs[:, 0].astype(np.int64)


def _check_records(
    data: NDArray[np.uint8], positions: NDArray[np.int64], channel_id: int, path: object
) -> None:
    try:
        head = gather_bytes(data, positions, 31)  # opcode, length, channel, sequence, times
    except IndexError as err:
        raise McapFormatError(str(err)) from err
    cids = np.ascontiguousarray(head[:, 9:11]).view("<u2")[:, 0]
    if np.any(head[:, 0] != OP_MESSAGE) or np.any(cids != channel_id):
        msg = f"MCAP message index does not match the records of {path}"
        raise McapFormatError(msg)


# --- reading an unclosed file ----------------------------------------------------------------


@dataclass(frozen=True)
class ScannedMessage:
    """Where one message of a scanned file is."""

    channel_id: int
    sequence: int
    log_time_ns: int
    publish_time_ns: int
    data: bytes


@dataclass
class Scan:
    """Everything complete in a file read record by record.

    Attributes:
        header: (profile, library) of the header record, or None.
        summary: Schemas, channels and metadata records found.
        messages: Every complete message, in file order.
        closed: The file ends with a footer and the magic (it was closed).
        valid_bytes: Length of the prefix of complete records (the rest is cut or damaged).
    """

    header: tuple[str, str] | None = None
    summary: Summary = field(default_factory=Summary)
    messages: list[ScannedMessage] = field(default_factory=list)
    closed: bool = False
    valid_bytes: int = 0


def scan(path: Path) -> Scan:
    """Read every complete record of an MCAP file from the start (closed or not).

    Messages in a chunk cut by the end of the file are kept up to the cut when the chunk is
    not compressed (a compressed chunk is only usable whole).

    Raises:
        McapFormatError: The file does not start with the MCAP magic.
    """
    data = path.read_bytes()
    if data[:8] != MAGIC:
        msg = "not an MCAP file (no magic at its start)"
        raise McapFormatError(msg)
    out = Scan(valid_bytes=8)
    at = 8
    end = len(data)
    while at + 9 <= end:
        opcode = data[at]
        (length,) = struct.unpack_from("<Q", data, at + 1)
        content, record_end = at + 9, at + 9 + length
        if record_end > end:
            if opcode == OP_CHUNK:
                _scan_cut_chunk(data, content, end, out)
            break
        try:
            _scan_record(data, opcode, content, record_end, out)
        except (McapFormatError, UnsupportedMcap, UnicodeDecodeError):
            break
        if opcode == OP_FOOTER:
            out.closed = data[record_end : record_end + 8] == MAGIC
            out.valid_bytes = record_end
            break
        at = record_end
        out.valid_bytes = at
    return out


def _scan_record(data: bytes, opcode: int, start: int, end: int, out: Scan) -> None:
    c = _Cursor(data, start, end)
    if opcode == OP_HEADER:
        out.header = (c.string(), c.string())
    elif opcode == OP_SCHEMA:
        schema = parse_schema(c)
        out.summary.schemas.setdefault(schema.id, schema)
    elif opcode == OP_CHANNEL:
        channel = parse_channel(c)
        out.summary.channels.setdefault(channel.id, channel)
    elif opcode == OP_MESSAGE:
        out.messages.append(_parse_message(c, end))
    elif opcode == OP_METADATA:
        name = c.string()
        out.summary.metadata[name] = c.string_map()
    elif opcode == OP_CHUNK:
        c.u64(), c.u64()  # message start and end time
        size, _crc = c.u64(), c.u32()
        compression = c.string()
        length = c.u64()
        payload = c.raw(length)
        inner = decompress(payload, compression, size) if compression else payload
        for op, s, e in records(inner, 0, len(inner)):
            _scan_record(inner, op, s, e, out)


def _scan_cut_chunk(data: bytes, content: int, end: int, out: Scan) -> None:
    """The complete records of a chunk cut by the end of the file (uncompressed only)."""
    c = _Cursor(data, content, end)
    try:
        c.u64(), c.u64(), c.u64(), c.u32()
        compression = c.string()
        c.u64()
    except McapFormatError:
        return
    if compression:
        return
    for op, s, e in records(data, c.at, end):
        try:
            _scan_record(data, op, s, e, out)
        except (McapFormatError, UnicodeDecodeError):
            return


def _parse_message(c: _Cursor, end: int) -> ScannedMessage:
    channel_id, sequence = c.u16(), c.u32()
    log_time, publish_time = c.u64(), c.u64()
    return ScannedMessage(channel_id, sequence, log_time, publish_time, c.raw(end - c.at))
