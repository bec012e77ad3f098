"""The Protocol 2.0 codec: the e-manual's golden packets, and property tests of the parser."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mecanum_hw.errors import ProtocolError
from mecanum_hw.protocol import (
    CRC_TABLE,
    HEADER,
    Instruction,
    Packet,
    StatusError,
    StreamParser,
    build_packet,
    crc16,
    error_label,
    exact_status,
    parse_packet,
    ping_packet,
    read_packet,
    status_from_packet,
    status_packet,
    stuff,
    unstuff,
    write_packet,
)

# ROBOTIS e-manual, Protocol 2.0, "Instruction Details" examples.
GOLDEN_PING_ID1 = bytes.fromhex("FF FF FD 00 01 03 00 01 19 4E")
GOLDEN_PING_STATUS_ID1 = bytes.fromhex("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D")
GOLDEN_READ_ID1_132_4 = bytes.fromhex("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15")
GOLDEN_WRITE_ID1_116_512 = bytes.fromhex("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89")


def test_golden_instruction_packets_are_built_byte_for_byte() -> None:
    assert ping_packet(1) == GOLDEN_PING_ID1
    assert read_packet(1, 132, 4) == GOLDEN_READ_ID1_132_4
    assert write_packet(1, 116, (512).to_bytes(4, "little")) == GOLDEN_WRITE_ID1_116_512


def test_golden_status_packet_parses_to_model_and_firmware() -> None:
    # The e-manual's PING answer: model number 1030 (0x0406, XM430-W350), firmware 0x26.
    status = status_from_packet(parse_packet(GOLDEN_PING_STATUS_ID1))
    assert (status.device_id, status.error_code, status.alert) == (1, 0, False)
    assert status.data == bytes.fromhex("06 04 26")
    assert status_packet(1, 0, bytes.fromhex("06 04 26")) == GOLDEN_PING_STATUS_ID1


def test_crc_table_is_the_e_manuals() -> None:
    # First and last entries of the e-manual's crc_table[256].
    assert CRC_TABLE[:8] == (0x0000, 0x8005, 0x800F, 0x000A, 0x801B, 0x001E, 0x0014, 0x8011)
    assert CRC_TABLE[-4:] == (0x0208, 0x820D, 0x8207, 0x0202)
    assert crc16(GOLDEN_PING_ID1[:-2]) == 0x4E19


def test_stuffing_examples() -> None:
    assert stuff(b"\x03\xff\xff\xfd\x00") == b"\x03\xff\xff\xfd\xfd\x00"
    assert stuff(b"\xff\xff\xfd\xff\xff\xfd") == b"\xff\xff\xfd\xfd\xff\xff\xfd\xfd"
    assert unstuff(b"\xff\xff\xfd\xfd\x01") == b"\xff\xff\xfd\x01"
    with pytest.raises(ProtocolError, match="stuffing"):
        unstuff(b"\x01\xff\xff\xfd\x00")


def test_stuffed_packet_counts_the_extra_byte_in_len() -> None:
    packet = write_packet(1, 0x10, b"\xff\xff\xfd\x00")
    # INST + 2 address + 4 data + 1 stuffing + 2 CRC = 10.
    assert packet[5:7] == (10).to_bytes(2, "little")
    assert HEADER not in packet[4:]
    parsed = parse_packet(packet)
    assert parsed.params == b"\x10\x00\xff\xff\xfd\x00"


def test_status_error_codes_and_alert_bit() -> None:
    status = status_from_packet(parse_packet(status_packet(200, 0x80 | 0x06)))
    assert status.error_code == StatusError.DATA_LIMIT_ERROR
    assert status.error_name == "Data Limit Error"
    assert status.alert
    names = [error_label(code) for code in range(1, 8)]
    assert names == [
        "Result Fail",
        "Instruction Error",
        "CRC Error",
        "Data Range Error",
        "Data Length Error",
        "Data Limit Error",
        "Access Error",
    ]
    assert error_label(0x33) == "Unknown Error 0x33"


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ProtocolError, match="device ID"):
        ping_packet(253)
    with pytest.raises(ProtocolError, match="length"):
        read_packet(1, 0, 0)
    with pytest.raises(ProtocolError, match="with 0 bytes"):
        write_packet(1, 0, b"")
    with pytest.raises(ProtocolError, match="CRC"):
        parse_packet(GOLDEN_PING_ID1[:-1] + b"\x00")
    with pytest.raises(ProtocolError, match="LEN"):
        parse_packet(GOLDEN_PING_ID1 + b"\x00")


def test_parser_splits_a_stream_cut_anywhere() -> None:
    stream = b"\x00\xff\xff" + GOLDEN_PING_STATUS_ID1 + b"junk\xff" + GOLDEN_READ_ID1_132_4
    for cut in range(len(stream) + 1):
        parser = StreamParser()
        packets = parser.feed(stream[:cut]) + parser.feed(stream[cut:])
        assert [p.instruction for p in packets] == [Instruction.STATUS, Instruction.READ]
        assert parser.bad_frames == 0


def test_parser_finds_a_good_packet_behind_a_frame_with_a_corrupted_len() -> None:
    broken = bytearray(GOLDEN_PING_ID1)
    broken[5] = 0x40  # LEN 64: swallows the next packet while waiting
    parser = StreamParser()
    packets = parser.feed(bytes(broken) + GOLDEN_READ_ID1_132_4 + bytes(64))
    assert [p.instruction for p in packets] == [Instruction.READ]
    assert parser.bad_frames == 1


def test_parser_needed_asks_for_the_rest_of_the_frame() -> None:
    parser = StreamParser()
    assert parser.needed() == 10
    parser.feed(GOLDEN_READ_ID1_132_4[:9])
    assert parser.needed() == len(GOLDEN_READ_ID1_132_4) - 9


device_ids = st.integers(min_value=0, max_value=252)
# Payloads rich in the header bytes, so that stuffing is exercised often.
payloads = st.lists(st.sampled_from([0x00, 0xFD, 0xFF, 0x01, 0x55]) | st.integers(0, 255)).map(
    bytes
)


@settings(max_examples=300, deadline=None)
@given(device_id=device_ids, instruction=st.integers(0, 255), params=payloads)
def test_round_trip_of_random_payloads(device_id: int, instruction: int, params: bytes) -> None:
    frame = build_packet(device_id, instruction, params)
    assert HEADER not in frame[4:]
    assert parse_packet(frame) == Packet(device_id, instruction, params)
    parser = StreamParser()
    assert parser.feed(b"\xff\xfd" + frame + b"\xff\xff\xfd") == [
        Packet(device_id, instruction, params)
    ]


@settings(max_examples=300, deadline=None)
@given(chunks=st.lists(st.binary(max_size=64), max_size=20))
def test_random_bytes_never_crash_the_parser(chunks: list[bytes]) -> None:
    parser = StreamParser()
    for chunk in chunks:
        for packet in parser.feed(chunk):
            assert 0 <= packet.device_id <= 255
        assert parser.needed() >= 1
    assert parser.packets * 10 <= sum(len(c) for c in chunks)
    assert parser.pending <= sum(len(c) for c in chunks)


@settings(max_examples=300, deadline=None)
@given(
    device_id=device_ids,
    params=payloads,
    where=st.integers(min_value=0),
    flip=st.integers(min_value=1, max_value=255),
    burst=st.booleans(),
)
def test_every_corrupted_frame_is_rejected_and_counted(
    device_id: int, params: bytes, where: int, flip: int, burst: bool
) -> None:
    frame = bytearray(build_packet(device_id, Instruction.STATUS, b"\x00" + params))
    # Corrupt one or two adjacent bytes among ID, INST, parameters and CRC: a burst of at most
    # 16 bits, which CRC-16 always detects (header and LEN corruptions are the next test's).
    positions = [4, *range(7, len(frame))]
    index = positions[where % len(positions)]
    frame[index] ^= flip
    if burst and index + 1 < len(frame) and index != 4:
        frame[index + 1] ^= 0xA5
    parser = StreamParser()
    assert parser.feed(bytes(frame)) == []
    assert parser.bad_frames >= 1
    with pytest.raises(ProtocolError):
        parse_packet(bytes(frame))


@settings(max_examples=200, deadline=None)
@given(
    params=payloads,
    where=st.integers(min_value=0, max_value=6),
    flip=st.integers(min_value=1, max_value=255),
)
def test_corrupted_header_or_len_loses_only_that_frame(
    params: bytes, where: int, flip: int
) -> None:
    good = build_packet(200, Instruction.STATUS, b"\x00" + params)
    frame = bytearray(good)
    frame[where] ^= flip
    parser = StreamParser()
    # The stream goes on (as on a live link): the next packets are still found.
    packets = parser.feed(bytes(frame) + good + good + bytes(1100))
    assert len(packets) >= 2
    assert all(p == parse_packet(good) for p in packets)


def _crc16_bytewise(data: bytes, crc: int = 0) -> int:
    # The e-manual's update_crc, one byte at a time.
    for byte in data:
        crc = ((crc << 8) ^ CRC_TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


@settings(max_examples=300, deadline=None)
@given(data=st.binary(max_size=300), cut=st.integers(min_value=0))
def test_crc16_two_bytes_at_a_time_is_the_e_manuals(data: bytes, cut: int) -> None:
    cut %= len(data) + 1
    assert crc16(data) == _crc16_bytewise(data)
    assert crc16(memoryview(data)) == crc16(bytearray(data)) == crc16(data)
    assert crc16(data[cut:], crc16(data[:cut])) == _crc16_bytewise(data)  # odd pieces too


@settings(max_examples=300, deadline=None)
@given(
    device_id=device_ids,
    error=st.sampled_from([0, 0, 0, 0x80, 0x07]),
    data=payloads,
    size_off=st.sampled_from([0, 0, 0, -1, 1]),
    flip=st.integers(min_value=-1, max_value=400),
    tail=st.sampled_from([b"", b"", b"\x00", b"\xff\xff\xfd"]),
)
def test_exact_status_takes_only_what_the_parser_takes_alike(
    device_id: int, error: int, data: bytes, size_off: int, flip: int, tail: bytes
) -> None:
    frame = bytearray(status_packet(device_id, error, data) + tail)
    if 0 <= flip < len(frame):
        frame[flip] ^= 0x21
    size = max(0, len(data) + size_off)
    fast = exact_status(bytes(frame), device_id, size)
    if fast is None:
        return  # the stream parser decides; nothing to compare
    packets = StreamParser().feed(bytes(frame))
    assert len(packets) == 1 and not tail
    assert fast == status_from_packet(packets[0])
    assert (fast.error_code, fast.alert, len(fast.data)) == (0, False, size)


def test_exact_status_takes_the_usual_poll_answer() -> None:
    data = bytes(range(108))
    assert exact_status(status_packet(200, 0, data), 200, 108) == status_from_packet(
        parse_packet(status_packet(200, 0, data))
    )
    assert exact_status(status_packet(200, 0, b""), 200, 0) is not None
    stuffed = b"\xff\xff\xfd" + data[3:]
    assert exact_status(status_packet(200, 0, stuffed), 200, 108) is None  # left to the parser
    assert exact_status(status_packet(200, 0x80, data), 200, 108) is None  # alert bit
    assert exact_status(status_packet(201, 0, data), 200, 108) is None
