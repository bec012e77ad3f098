"""Our codec against ROBOTIS's DynamixelSDK, an independent Protocol 2.0 implementation.

Both ways: the SDK's packets for a request equal ours (captured from the pty the SDK writes to),
and the SDK as master pings and reads an OpenCR (the Python fake here, the C++ virtual OpenCR
when it is built).
"""

from __future__ import annotations

import os
import select
import struct
import tty
from collections.abc import Callable, Iterator

import pytest

dynamixel_sdk = pytest.importorskip("dynamixel_sdk", reason="pip install dynamixel-sdk")

from helpers.fake_opencr import FakeOpenCR  # noqa: E402
from helpers.virtual_opencr import VirtualOpenCR  # noqa: E402

from mecanum_hw import control_table as ct  # noqa: E402
from mecanum_hw.protocol import ping_packet, read_packet, write_packet  # noqa: E402


@pytest.fixture
def sdk_on_pty() -> Iterator[tuple[object, object, int]]:
    master, slave = os.openpty()
    tty.setraw(slave)
    port = dynamixel_sdk.PortHandler(os.ttyname(slave))
    assert port.openPort()
    handler = dynamixel_sdk.PacketHandler(2.0)
    yield port, handler, master
    port.closePort()
    os.close(slave)
    os.close(master)


def _sent(master: int, call: Callable[[], object]) -> bytes:
    call()  # nobody answers: the SDK times out after a few tens of ms
    data = b""
    while select.select([master], [], [], 0.05)[0]:
        data += os.read(master, 4096)
    return data


def test_our_packets_equal_the_sdks(sdk_on_pty: tuple) -> None:
    port, h, master = sdk_on_pty
    assert _sent(master, lambda: h.ping(port, 200)) == ping_packet(200)
    assert _sent(master, lambda: h.readTxRx(port, 200, 64, 104)) == read_packet(200, 64, 104)
    assert _sent(master, lambda: h.write4ByteTxRx(port, 1, 116, 512)) == write_packet(
        1, 116, struct.pack("<I", 512)
    )
    goals = ct.encode_goals([1.0, -2.0, 3.0, -4.0], 77)
    assert _sent(master, lambda: h.writeTxRx(port, 200, 16, 20, list(goals))) == write_packet(
        200, 16, goals
    )
    # A payload that needs byte stuffing. The Python SDK 4.1's txPacket drops the result of its
    # own addStuffing when stuffing lengthens the packet, so it sends such a packet unstuffed;
    # its addStuffing (applied here by hand, CRC recomputed) gives exactly our bytes.
    stuffed = bytes([0xFF, 0xFF, 0xFD, 0x00, 0xFF, 0xFF, 0xFD])
    sent = _sent(master, lambda: h.writeTxRx(port, 7, 300, 7, list(stuffed)))
    fixed = h.addStuffing(list(sent))
    length = fixed[5] | fixed[6] << 8
    crc = h.updateCRC(0, fixed, length + 5)
    fixed[length + 5 : length + 7] = [crc & 0xFF, crc >> 8]
    assert bytes(fixed[: length + 7]) == write_packet(7, 300, stuffed)
    assert sent[5] + 2 == length  # two FF FF FD sequences, two stuffing bytes


@pytest.fixture(autouse=True)
def _patient_sdk(monkeypatch: pytest.MonkeyPatch) -> None:
    """The SDK waits 2 x its USB latency timer (16 ms) + 2 ms for an answer: 34 ms, which a
    board served by a Python thread (or a process) on a loaded 2-core machine misses now and
    then (about 1 run in 20). The answers are checked here, not the board's speed."""
    monkeypatch.setattr(dynamixel_sdk.port_handler, "LATENCY_TIMER", 250)


def _sdk_session(path: str) -> tuple[object, object]:
    port = dynamixel_sdk.PortHandler(path)
    assert port.openPort()
    return port, dynamixel_sdk.PacketHandler(2.0)


def _check_sdk_master(path: str) -> None:
    port, h = _sdk_session(path)
    try:
        model, result, error = h.ping(port, ct.DEVICE_ID)
        assert (result, error) == (dynamixel_sdk.COMM_SUCCESS, 0), h.getTxRxResult(result)
        assert model == ct.MODEL_NUMBER
        data, result, error = h.readTxRx(
            port, ct.DEVICE_ID, ct.POLL_BLOCK_ADDRESS, ct.POLL_BLOCK_SIZE
        )
        assert (result, error) == (dynamixel_sdk.COMM_SUCCESS, 0)
        state = ct.decode_poll_block(bytes(data))
        assert 9.0 < state.battery_v < 13.0
        result, error = h.write4ByteTxRx(port, ct.DEVICE_ID, 16, 4242)
        assert (result, error) == (dynamixel_sdk.COMM_SUCCESS, 0)
        echo, result, error = h.read4ByteTxRx(port, ct.DEVICE_ID, 68)
        assert (echo, result, error) == (4242, dynamixel_sdk.COMM_SUCCESS, 0)
        # A read-only field refuses a write with Access Error; a bad time-out with Data Limit Error.
        result, error = h.write2ByteTxRx(port, ct.DEVICE_ID, 0, 1)
        assert (result, error) == (dynamixel_sdk.COMM_SUCCESS, 7)
        result, error = h.write2ByteTxRx(port, ct.DEVICE_ID, 8, 5)
        assert (result, error) == (dynamixel_sdk.COMM_SUCCESS, 6)
    finally:
        port.closePort()


def test_sdk_as_master_against_the_python_fake() -> None:
    fake = FakeOpenCR()
    try:
        _check_sdk_master(fake.path)
    finally:
        fake.close()


def test_sdk_as_master_against_the_virtual_opencr() -> None:
    board = VirtualOpenCR()
    try:
        _check_sdk_master(board.path)
    finally:
        board.stop()
