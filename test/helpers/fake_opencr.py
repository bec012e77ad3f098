"""A small Python OpenCR for tests: the control table served on a pseudo-terminal.

It is written from the control table and the e-manual, independently of the client, and is used
where the C++ ``virtual_opencr`` is not needed (client and driver unit tests). Wheels follow their
goals at once; the command time-out, torque and the error codes behave as the firmware's README
says.
"""

from __future__ import annotations

import contextlib
import os
import select
import struct
import threading
import time
import tty

import numpy as np

from mecanum_hw import control_table as ct
from mecanum_hw.protocol import Instruction, StatusError, StreamParser, status_packet


class FakeOpenCR:
    """Serve the OpenCR control table on a fresh pty; ``path`` is the slave side to open."""

    def __init__(self, *, device_id: int = ct.DEVICE_ID, battery_mv: int = 11800) -> None:
        self.device_id = device_id
        self.master, slave = os.openpty()
        self.path = os.ttyname(slave)
        # Keep the slave open ourselves so that the master never sees EIO between clients.
        self._slave = slave
        tty.setraw(slave)
        self.table = bytearray(256)
        struct.pack_into("<HBB", self.table, 0, ct.MODEL_NUMBER, ct.FIRMWARE_VERSION, device_id)
        struct.pack_into("<HHBB", self.table, 8, 500, 10500, 0x0A, 1)
        struct.pack_into("<H", self.table, 74, battery_mv)
        self.silent = False
        self.extra_status = 0  # board_status bits a test raises by hand
        self.refuse_torque = False  # answer Result Fail to torque on (as at low battery)
        self.corrupt_next = 0
        self.requests = 0
        self.writes: list[tuple[int, bytes]] = []
        self._parser = StreamParser()
        self._positions = np.zeros(4)
        self._last_goal_s = time.monotonic()
        self._t0 = time.monotonic()
        self._last_s = self._t0
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    # -- helpers for tests --------------------------------------------------------------

    def field(self, name: str) -> int | tuple[int, ...]:
        f = ct.FIELD[name]
        with self._lock:
            values = struct.unpack_from(f"<{f.count}{f.fmt}", self.table, f.address)
        return values[0] if f.count == 1 else values

    def close(self) -> None:
        """Unplug: stop serving and close both ends of the pty."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        for fd in (self.master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    # -- device -------------------------------------------------------------------------

    def _serve(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.005)
            self._simulate()
            if not ready:
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            for packet in self._parser.feed(data):
                if packet.device_id not in (self.device_id, 0xFE) or packet.is_status:
                    continue
                self.requests += 1
                if self.silent:
                    continue
                answer = self._answer(packet.instruction, packet.params)
                if self.corrupt_next > 0:
                    self.corrupt_next -= 1
                    answer = answer[:-1] + bytes([answer[-1] ^ 0x5A])
                os.write(self.master, answer)

    def _answer(self, instruction: int, params: bytes) -> bytes:
        def status(error: int = 0, data: bytes = b"") -> bytes:
            return status_packet(self.device_id, error, data)

        with self._lock:
            if instruction == Instruction.PING:
                return status(0, self.table[0:3])
            if instruction == Instruction.READ and len(params) == 4:
                address, size = struct.unpack("<HH", params)
                if size == 0:
                    return status(StatusError.DATA_LENGTH_ERROR)
                if address + size > ct.FIELDS[-1].end:
                    return status(StatusError.ACCESS_ERROR)
                return status(0, bytes(self.table[address : address + size]))
            if instruction == Instruction.WRITE and len(params) >= 3:
                address, data = struct.unpack_from("<H", params)[0], params[2:]
                return status(self._write(address, data))
            return status(StatusError.INSTRUCTION_ERROR)

    def _write(self, address: int, data: bytes) -> int:
        end = address + len(data)
        if end > ct.FIELDS[-1].end:
            return StatusError.ACCESS_ERROR
        for f in ct.FIELDS:
            overlaps = f.address < end and address < f.end
            if overlaps and f.access is ct.Access.READ:
                return StatusError.ACCESS_ERROR
        if self.refuse_torque and address <= 13 < end and data[13 - address] == 1:
            return StatusError.RESULT_FAIL
        if address <= 8 < end:
            (timeout_ms,) = struct.unpack_from("<H", data, 8 - address)
            if not 20 <= timeout_ms <= 10000:
                return StatusError.DATA_LIMIT_ERROR
        self.writes.append((address, bytes(data)))
        self.table[address:end] = data
        if address <= 16 < end:
            self.table[68:72] = self.table[16:20]
        if address < 36 and end > 20:
            self._last_goal_s = time.monotonic()
        return 0

    def _simulate(self) -> None:
        now = time.monotonic()
        with self._lock:
            dt, self._last_s = now - self._last_s, now
            timeout_s = struct.unpack_from("<H", self.table, 8)[0] * 1e-3
            timed_out = now - self._last_goal_s > timeout_s
            torque = self.table[13] == 1
            goals = np.array(struct.unpack_from("<4i", self.table, 20), dtype=float) * 1e-3
            velocity = goals if torque and not timed_out else np.zeros(4)
            self._positions += velocity * dt
            status = int(torque) | (int(timed_out) << 1) | self.extra_status
            struct.pack_into("<I", self.table, 64, int((now - self._t0) * 1e3) & 0xFFFFFFFF)
            struct.pack_into("<H", self.table, 72, status)
            struct.pack_into("<4i", self.table, 80, *np.rint(velocity * 1e3).astype(int))
            struct.pack_into("<4i", self.table, 96, *np.rint(self._positions * 1e3).astype(int))
            struct.pack_into("<4f", self.table, 144, 1.0, 0.0, 0.0, 0.0)
            struct.pack_into("<3f", self.table, 132, 0.0, 0.0, 9.81)
