"""Dynamixel Protocol 2.0, master side: build and parse packets. Pure: bytes in, bytes out.

A packet on the wire::

    FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM ... | CRC_L CRC_H

``LEN`` counts the bytes after itself (INST, the parameters after stuffing, and the CRC). A
status packet has INST = 0x55 and its first parameter is the ERROR byte. Inside INST..PARAM
every ``FF FF FD`` is sent as ``FF FF FD FD`` (byte stuffing) so that the header can never occur
in a payload; the CRC-16 (polynomial 0x8005, initial value 0, MSB first, the e-manual's table
algorithm) covers everything from the header to the last stuffed parameter.

Reference: ROBOTIS e-manual, "DYNAMIXEL Protocol 2.0" (emanual.robotis.com/docs/en/dxl/protocol2).
"""

from __future__ import annotations

import enum
import functools
import struct
from dataclasses import dataclass

from mecanum_hw.errors import ProtocolError

HEADER = b"\xff\xff\xfd\x00"
"""The four bytes that start every packet."""

BROADCAST_ID = 0xFE
MAX_DEVICE_ID = 0xFC
"""IDs 0..252 address one device; 253 is reserved and 254 is the broadcast ID."""

MIN_LENGTH = 3
"""Smallest LEN: INST and the two CRC bytes."""

MAX_LENGTH = 1024 - 7
"""Largest LEN the parser accepts (the 1 KiB receive buffer of ROBOTIS's SDK, less the 7 bytes
in front of INST); a longer LEN is taken for corruption."""

_PREFIX = 7  # header (4), ID (1), LEN (2): the bytes before INST
_STUFF_TRIGGER = b"\xff\xff\xfd"


class Instruction(enum.IntEnum):
    """Instruction codes of Protocol 2.0 (the ones this suite uses and a few more)."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    REBOOT = 0x08
    CLEAR = 0x10
    STATUS = 0x55
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    BULK_READ = 0x92
    BULK_WRITE = 0x93


class StatusError(enum.IntEnum):
    """The error number in bits 0..6 of a status packet's ERROR byte."""

    NONE = 0x00
    RESULT_FAIL = 0x01
    INSTRUCTION_ERROR = 0x02
    CRC_ERROR = 0x03
    DATA_RANGE_ERROR = 0x04
    DATA_LENGTH_ERROR = 0x05
    DATA_LIMIT_ERROR = 0x06
    ACCESS_ERROR = 0x07

    @property
    def label(self) -> str:
        """The e-manual's name, e.g. ``"Data Limit Error"``."""
        return _ERROR_LABELS[self]


_ERROR_LABELS = {
    StatusError.NONE: "No Error",
    StatusError.RESULT_FAIL: "Result Fail",
    StatusError.INSTRUCTION_ERROR: "Instruction Error",
    StatusError.CRC_ERROR: "CRC Error",
    StatusError.DATA_RANGE_ERROR: "Data Range Error",
    StatusError.DATA_LENGTH_ERROR: "Data Length Error",
    StatusError.DATA_LIMIT_ERROR: "Data Limit Error",
    StatusError.ACCESS_ERROR: "Access Error",
}

ALERT_BIT = 0x80
"""Bit 7 of the ERROR byte: the device has a hardware problem (see its hardware error status)."""


def error_label(code: int) -> str:
    """The e-manual's name of an error number (bits 0..6), or ``"Unknown Error 0xNN"``."""
    try:
        return StatusError(code).label
    except ValueError:
        return f"Unknown Error 0x{code:02X}"


def _make_crc_table() -> tuple[int, ...]:
    table = []
    for index in range(256):
        crc = index << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


CRC_TABLE = _make_crc_table()
"""The 256-entry table of the e-manual's ``update_crc`` (polynomial 0x8005, MSB first)."""


def _make_crc_high_table() -> tuple[int, ...]:
    # Two bytes shift the 16-bit register out completely, so the register after them is a
    # linear function of w = register ^ (first << 8 | second): the part of w's high byte
    # (this table) XOR the part of its low byte (CRC_TABLE itself).
    return tuple(((crc << 8) & 0xFF00) ^ CRC_TABLE[crc >> 8] for crc in CRC_TABLE)


_CRC_HIGH = _make_crc_high_table()


def crc16(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """CRC-16 of Protocol 2.0 over ``data``, continuing from ``crc`` (0 for a new packet)."""
    high, low = _CRC_HIGH, CRC_TABLE
    crc &= 0xFFFF
    size = len(data)
    for word in struct.unpack_from(f">{size >> 1}H", data):
        w = word ^ crc
        crc = high[w >> 8] ^ low[w & 0xFF]
    if size & 1:
        crc = ((crc << 8) & 0xFF00) ^ CRC_TABLE[(crc >> 8) ^ data[size - 1]]
    return crc


def stuff(region: bytes) -> bytes:
    """Insert an ``FD`` after every ``FF FF FD`` of INST..PARAM (what a sender does).

    Args:
        region: The instruction byte and the parameters, as meant.

    Returns:
        The bytes as they go on the wire.
    """
    return region.replace(_STUFF_TRIGGER, _STUFF_TRIGGER + b"\xfd")


def unstuff(region: bytes) -> bytes:
    """Undo :func:`stuff`: every ``FF FF FD FD`` becomes ``FF FF FD``.

    Raises:
        ProtocolError: An ``FF FF FD`` not followed by the stuffing ``FD`` (no sender makes it).
    """
    if _STUFF_TRIGGER not in region:
        return bytes(region)
    out = bytearray()
    start = 0
    while True:
        hit = region.find(_STUFF_TRIGGER, start)
        if hit < 0:
            out += region[start:]
            return bytes(out)
        end = hit + len(_STUFF_TRIGGER)
        if region[end : end + 1] != b"\xfd":
            msg = f"FF FF FD at offset {hit} of the payload is not followed by the stuffing byte FD"
            raise ProtocolError(msg)
        out += region[start:end]
        start = end + 1


def _check_id(device_id: int, *, broadcast_ok: bool = True) -> None:
    allowed = device_id == BROADCAST_ID and broadcast_ok
    if not (0 <= device_id <= MAX_DEVICE_ID or allowed):
        msg = (
            f"device ID {device_id} out of range: 0..{MAX_DEVICE_ID} or {BROADCAST_ID} (broadcast)"
        )
        raise ProtocolError(msg)


def build_packet(device_id: int, instruction: int, params: bytes = b"") -> bytes:
    """One complete packet: header, ID, LEN, instruction, stuffed parameters, CRC.

    Args:
        device_id: 0..252, or 254 for broadcast.
        instruction: Instruction byte (see :class:`Instruction`; 0x55 for a status packet).
        params: Parameters before stuffing (for a status packet: the ERROR byte, then the data).

    Raises:
        ProtocolError: ID or instruction out of range, or the packet too long.
    """
    _check_id(device_id)
    if not 0 <= instruction <= 0xFF:
        raise ProtocolError(f"instruction 0x{instruction:X} does not fit in one byte")
    body = stuff(bytes([instruction]) + bytes(params))
    length = len(body) + 2
    if length > MAX_LENGTH:
        raise ProtocolError(f"packet LEN {length} exceeds the maximum {MAX_LENGTH}")
    frame = HEADER + struct.pack("<BH", device_id, length) + body
    return frame + struct.pack("<H", crc16(frame))


@functools.lru_cache(maxsize=16)
def ping_packet(device_id: int) -> bytes:
    """PING instruction packet."""
    return build_packet(device_id, Instruction.PING)


@functools.lru_cache(maxsize=64)
def read_packet(device_id: int, address: int, length: int) -> bytes:
    """READ instruction packet: ``length`` bytes from control-table ``address``.

    Memoized: a poll sends the same one every cycle.

    Raises:
        ProtocolError: Address or length outside 0..65535, or a zero length.
    """
    if not (0 <= address <= 0xFFFF and 1 <= length <= 0xFFFF):
        raise ProtocolError(f"READ address {address} / length {length} out of range")
    return build_packet(device_id, Instruction.READ, struct.pack("<HH", address, length))


def write_packet(device_id: int, address: int, data: bytes) -> bytes:
    """WRITE instruction packet: ``data`` to control-table ``address``.

    Raises:
        ProtocolError: Address outside 0..65535 or no data.
    """
    if not (0 <= address <= 0xFFFF and data):
        raise ProtocolError(f"WRITE address {address} with {len(data)} bytes is not valid")
    return build_packet(device_id, Instruction.WRITE, struct.pack("<H", address) + bytes(data))


def status_packet(device_id: int, error: int = 0, data: bytes = b"") -> bytes:
    """STATUS packet as a device sends it (for tests and emulators)."""
    _check_id(device_id, broadcast_ok=False)
    return build_packet(device_id, Instruction.STATUS, bytes([error & 0xFF]) + bytes(data))


@dataclass(frozen=True)
class Packet:
    """One received packet, parameters unstuffed.

    Attributes:
        device_id: ID byte.
        instruction: Instruction byte (0x55 for a status packet).
        params: The parameters after unstuffing.
    """

    device_id: int
    instruction: int
    params: bytes

    @property
    def is_status(self) -> bool:
        """True for a status packet."""
        return self.instruction == Instruction.STATUS


@dataclass(frozen=True)
class Status:
    """A device's answer.

    Attributes:
        device_id: Who answered.
        error_code: Bits 0..6 of the ERROR byte (0 = no error).
        alert: Bit 7 of the ERROR byte (the device has a hardware problem).
        data: The parameters after the ERROR byte (e.g. the bytes read).
    """

    device_id: int
    error_code: int
    alert: bool
    data: bytes

    @property
    def error_name(self) -> str:
        """The e-manual's name of :attr:`error_code`."""
        return error_label(self.error_code)


def status_from_packet(packet: Packet) -> Status:
    """Interpret a packet as a status packet.

    Raises:
        ProtocolError: It is not a status packet or has no ERROR byte.
    """
    if not packet.is_status:
        msg = (
            f"packet from ID {packet.device_id} is instruction 0x{packet.instruction:02X}, "
            "not a status"
        )
        raise ProtocolError(msg)
    if not packet.params:
        raise ProtocolError(f"status packet from ID {packet.device_id} has no ERROR byte")
    error = packet.params[0]
    return Status(packet.device_id, error & ~ALERT_BIT, bool(error & ALERT_BIT), packet.params[1:])


def parse_packet(frame: bytes) -> Packet:
    """Parse exactly one complete packet.

    Raises:
        ProtocolError: Wrong header, LEN not matching the size, bad CRC or bad stuffing.
    """
    frame = bytes(frame)
    if len(frame) < _PREFIX + MIN_LENGTH or not frame.startswith(HEADER):
        raise ProtocolError(f"not a Protocol 2.0 packet: {frame[:8].hex(' ')}")
    device_id, length = struct.unpack_from("<BH", frame, 4)
    if length != len(frame) - _PREFIX:
        msg = f"LEN {length} does not match the {len(frame) - _PREFIX} bytes after it"
        raise ProtocolError(msg)
    return _decode_frame(frame, device_id)


@functools.lru_cache(maxsize=64)
def _status_prefix(device_id: int, data_size: int) -> bytes:
    # Header, ID, LEN, INST = STATUS, ERROR = 0 of an answer with data_size unstuffed data bytes.
    return HEADER + struct.pack("<BHBB", device_id, data_size + 4, Instruction.STATUS, 0)


def exact_status(frame: bytes, device_id: int, data_size: int) -> Status | None:
    """``frame`` as the error-free answer of ``device_id`` with ``data_size`` data bytes, or None.

    The usual answer to a poll, checked in one go: ``frame`` must be exactly one such status
    packet, its data free of stuffing, its CRC good. For anything else (None) the caller falls
    back to :class:`StreamParser`, which takes the same frames to the same :class:`Status`.
    """
    size = _PREFIX + 4 + data_size  # INST, ERROR, the data, CRC
    if (
        len(frame) != size
        or data_size + 4 > MAX_LENGTH
        or not frame.startswith(_status_prefix(device_id, data_size))
        or frame.find(_STUFF_TRIGGER, _PREFIX, size - 2) >= 0
        or crc16(memoryview(frame)[:-2]) != frame[-2] | frame[-1] << 8
    ):
        return None
    return Status(device_id, 0, False, frame[_PREFIX + 2 : -2])


def _decode_frame(frame: bytes, device_id: int) -> Packet:
    (expected,) = struct.unpack_from("<H", frame, len(frame) - 2)
    actual = crc16(memoryview(frame)[:-2])
    if actual != expected:
        raise ProtocolError(
            f"CRC mismatch: packet says 0x{expected:04X}, bytes give 0x{actual:04X}"
        )
    region = unstuff(frame[_PREFIX:-2])
    return Packet(device_id, region[0], region[1:])


class StreamParser:
    """Splits a byte stream into packets; skips garbage and counts what it threw away.

    Feed it whatever the port returned; it returns the complete, valid packets. A frame that
    fails a check (CRC, LEN, stuffing) is counted in :attr:`bad_frames`, and the search for the
    next header resumes one byte after the bad frame's start, so a good packet hidden behind a
    corrupted LEN is still found.

    Args:
        max_length: Largest LEN taken for real; a bigger one counts as a bad frame at once.
    """

    def __init__(self, *, max_length: int = MAX_LENGTH) -> None:
        self._buffer = bytearray()
        self._max_length = max_length
        self.bad_frames = 0
        """Frames with a header that failed a check."""
        self.discarded_bytes = 0
        """Bytes dropped while searching for a header (garbage, or the start of bad frames)."""
        self.packets = 0
        """Valid packets returned so far."""

    @property
    def pending(self) -> int:
        """Bytes held back waiting for the rest of a frame."""
        return len(self._buffer)

    def reset(self) -> None:
        """Forget a partial frame (e.g. before a new request); the counters stay."""
        self.discarded_bytes += len(self._buffer)
        self._buffer.clear()

    def needed(self) -> int:
        """Smallest number of further bytes that can complete the frame in progress (>= 1)."""
        buf = self._buffer
        if len(buf) >= _PREFIX and buf.startswith(HEADER):
            length = int(buf[5]) | int(buf[6]) << 8
            return max(1, _PREFIX + length - len(buf))
        return max(1, _PREFIX + MIN_LENGTH - len(buf))

    def feed(self, data: bytes) -> list[Packet]:
        """Add received bytes; return every packet they complete, in order."""
        self._buffer += data
        out: list[Packet] = []
        buf = self._buffer
        while buf:
            start = buf.find(HEADER)
            if start < 0:
                # Keep a tail that may be the beginning of a header split across reads.
                keep = next(
                    (k for k in (3, 2, 1) if buf.endswith(HEADER[:k])),
                    0,
                )
                self.discarded_bytes += len(buf) - keep
                del buf[: len(buf) - keep]
                return out
            if start:
                self.discarded_bytes += start
                del buf[:start]
            if len(buf) < _PREFIX:
                return out
            device_id, length = struct.unpack_from("<BH", buf, 4)
            if not MIN_LENGTH <= length <= self._max_length:
                self._reject()
                continue
            if len(buf) < _PREFIX + length:
                return out
            frame = bytes(buf[: _PREFIX + length])
            try:
                packet = _decode_frame(frame, device_id)
            except ProtocolError:
                self._reject()
                continue
            del buf[: len(frame)]
            self.packets += 1
            out.append(packet)
        return out

    def _reject(self) -> None:
        self.bad_frames += 1
        self.discarded_bytes += 1
        del self._buffer[:1]
