"""Protocol 2.0 master for the OpenCR over a serial port (pyserial), with bounded waits and retries.

The port comes in through the constructor (anything with pyserial's ``read``/``write``/
``timeout``/``reset_input_buffer``), so tests can hand in a pty or a fake. Reads never busy-poll:
each ``read(n)`` asks for the bytes the frame in progress still needs and blocks in the driver for
at most what is left of the answer's deadline.
"""

from __future__ import annotations

import contextlib
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import serial
from numpy.typing import ArrayLike

from mecanum_hw import control_table as ct
from mecanum_hw.errors import DeviceError, LinkError, PortLostError, ProtocolError
from mecanum_hw.protocol import (
    Status,
    StatusError,
    StreamParser,
    ping_packet,
    read_packet,
    status_from_packet,
    write_packet,
)

try:  # pyserial's POSIX backend lets termios.error (not an OSError) escape from a vanished tty
    import termios

    _PORT_ERRORS: tuple[type[BaseException], ...] = (
        serial.SerialException,
        OSError,
        termios.error,
    )
except ImportError:  # pragma: no cover (Windows)
    _PORT_ERRORS = (serial.SerialException, OSError)


class SerialPort(Protocol):
    """The part of ``serial.Serial`` the client uses."""

    timeout: float | None

    def read(self, size: int = 1) -> bytes:
        """Up to ``size`` bytes; fewer when ``timeout`` passes."""
        ...

    def write(self, data: bytes, /) -> int | None:
        """Send ``data``."""
        ...

    def reset_input_buffer(self) -> None:
        """Drop received bytes not read yet."""
        ...

    def close(self) -> None:
        """Release the port."""
        ...


def open_serial(url: str, *, baud_rate: int = 1_000_000, timeout_s: float = 0.02) -> SerialPort:
    """Open a serial port by device path or pyserial URL (``/dev/ttyACM0``, ``loop://``).

    USB CDC (the OpenCR) ignores the baud rate; a real UART (a U2D2) needs the servos' rate.

    Raises:
        PortLostError: The port does not exist or cannot be opened.
    """
    try:
        port: SerialPort = serial.serial_for_url(
            url, baudrate=baud_rate, timeout=timeout_s, write_timeout=max(timeout_s, 0.1)
        )
    except (*_PORT_ERRORS, ValueError) as err:  # type: ignore[misc]
        raise PortLostError(f"cannot open serial port {url!r}: {err}") from err
    return port


@dataclass
class LinkStats:
    """Counters of one client (they only grow).

    Attributes:
        requests: Instruction packets sent, retries included.
        answers: Valid status packets taken as an answer.
        bad_frames: Frames with a header that failed a check (CRC, LEN, stuffing), plus
            answers of the wrong shape.
        timeouts: Attempts that got no valid answer in time.
        retries: Attempts repeated after a time-out or a bad answer.
        device_errors: Answers carrying an error code.
        bytes_sent: Bytes written to the port.
        bytes_received: Bytes read from the port.
    """

    requests: int = 0
    answers: int = 0
    bad_frames: int = 0
    timeouts: int = 0
    retries: int = 0
    device_errors: int = 0
    bytes_sent: int = 0
    bytes_received: int = 0


@dataclass(frozen=True)
class PingInfo:
    """The PING answer: model number and firmware version."""

    model_number: int
    firmware_version: int


class OpenCR:
    """The OpenCR board (or any Protocol 2.0 device) behind a serial port.

    Args:
        port: An open serial port (see :func:`open_serial`); the client closes it in :meth:`close`.
        device_id: The device's ID (the OpenCR answers as 200).
        response_timeout_s: Longest wait for one answer, s.
        retries: Further attempts after a time-out, a bad frame or a CRC error reported by the
            device (a WRITE of goals is idempotent, so repeating it is safe).
        clock: Monotonic clock, s (tests may pass their own).
    """

    def __init__(
        self,
        port: SerialPort,
        *,
        device_id: int = ct.DEVICE_ID,
        response_timeout_s: float = 0.02,
        retries: int = 2,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if response_timeout_s <= 0.0 or retries < 0:
            msg = f"response_timeout_s {response_timeout_s} must be > 0, retries {retries} >= 0"
            raise ValueError(msg)
        self.port = port
        self.device_id = device_id
        self.response_timeout_s = response_timeout_s
        self.retries = retries
        self.stats = LinkStats()
        self._clock = clock
        self._parser = StreamParser()
        self._heartbeat = 0

    def close(self) -> None:
        """Close the port (errors while closing a vanished port are ignored)."""
        with contextlib.suppress(*_PORT_ERRORS):
            self.port.close()

    # -- one request, one answer ------------------------------------------------------------

    def transact(
        self, packet: bytes, *, data_size: int | None = 0, what: str = "request"
    ) -> Status:
        """Send an instruction packet and wait for this device's status packet.

        Args:
            packet: The instruction packet (see :mod:`mecanum_hw.protocol`).
            data_size: Expected number of data bytes in the answer (None: any).
            what: Words for error messages, e.g. ``"READ 64..171"``.

        Returns:
            The status (error code 0).

        Raises:
            DeviceError: The device answered with an error code (not retried, except CRC Error).
            LinkError: No valid answer after all attempts.
            PortLostError: The port failed (vanished, closed).
        """
        last_problem = "no answer"
        for attempt in range(self.retries + 1):
            if attempt:
                self.stats.retries += 1
            if not self._send(packet):
                self.stats.timeouts += 1
                last_problem = "the device did not take the request within the write time-out"
                continue
            status = self._receive(data_size)
            if status is None:
                self.stats.timeouts += 1
                last_problem = f"no valid answer within {self.response_timeout_s * 1e3:.0f} ms"
                continue
            if status.error_code == StatusError.CRC_ERROR:
                self.stats.device_errors += 1
                last_problem = "the device saw a CRC error in our packet"
                continue
            if status.error_code:
                self.stats.device_errors += 1
                raise DeviceError(
                    f"device {self.device_id} refused {what}: {status.error_name} "
                    f"(0x{status.error_code:02X}){', alert bit set' if status.alert else ''}",
                    code=status.error_code,
                    code_name=status.error_name,
                    alert=status.alert,
                )
            return status
        msg = (
            f"{what} to device {self.device_id}: {last_problem} after {self.retries + 1} attempt(s)"
        )
        raise LinkError(msg)

    def _send(self, packet: bytes) -> bool:
        """Send; False when the device did not take the bytes within the write time-out."""
        self._parser.reset()
        self.stats.requests += 1
        try:
            self.port.reset_input_buffer()  # a late answer to an earlier attempt must not count
            self.port.write(packet)
        except serial.SerialTimeoutException:
            # The port is there but the device is not reading (a busy board, a loaded host):
            # a failed attempt like a missing answer, not a lost port.
            return False
        except _PORT_ERRORS as err:
            raise PortLostError(f"serial port failed while writing: {err}") from err
        self.stats.bytes_sent += len(packet)
        return True

    def _receive(self, data_size: int | None) -> Status | None:
        deadline = self._clock() + self.response_timeout_s
        bad_before = self._parser.bad_frames
        try:
            while (remaining := deadline - self._clock()) > 0.0:
                # pyserial reconfigures the tty on every change of timeout: only change it
                # when it is off by more than a couple of milliseconds.
                if self.port.timeout is None or abs(self.port.timeout - remaining) > 0.002:
                    self.port.timeout = remaining
                chunk = self.port.read(self._parser.needed())
                self.stats.bytes_received += len(chunk)
                for packet in self._parser.feed(chunk):
                    if not packet.is_status or packet.device_id != self.device_id:
                        continue  # an echo of our own packet, or another device on the bus
                    try:
                        status = status_from_packet(packet)
                    except ProtocolError:
                        self.stats.bad_frames += 1
                        continue
                    wrong_size = data_size is not None and len(status.data) != data_size
                    if status.error_code == 0 and wrong_size:
                        self.stats.bad_frames += 1
                        continue
                    self.stats.answers += 1
                    return status
        except _PORT_ERRORS as err:
            raise PortLostError(f"serial port failed while reading: {err}") from err
        finally:
            self.stats.bad_frames += self._parser.bad_frames - bad_before
        return None

    # -- control table access --------------------------------------------------------------

    def ping(self) -> PingInfo:
        """PING the device: its model number and firmware version."""
        status = self.transact(ping_packet(self.device_id), data_size=3, what="PING")
        model, version = struct.unpack("<HB", status.data)
        return PingInfo(model, version)

    def read(self, address: int, size: int) -> bytes:
        """Read ``size`` bytes of the control table from ``address``."""
        packet = read_packet(self.device_id, address, size)
        what = f"READ {address}..{address + size - 1}"
        return self.transact(packet, data_size=size, what=what).data

    def write(self, address: int, data: bytes) -> None:
        """Write ``data`` to the control table at ``address``."""
        packet = write_packet(self.device_id, address, data)
        what = f"WRITE {address}..{address + len(data) - 1}"
        self.transact(packet, data_size=0, what=what)

    def read_state(self) -> ct.BoardState:
        """Read and decode the poll block."""
        return ct.decode_poll_block(self.read(ct.POLL_BLOCK_ADDRESS, ct.POLL_BLOCK_SIZE))

    def write_goals(self, wheel_speeds_rad_s: ArrayLike, heartbeat: int) -> None:
        """Write the heartbeat and the four goal wheel speeds (rad/s, FL FR RL RR) in one packet."""
        self.write(ct.GOAL_BLOCK_ADDRESS, ct.encode_goals(wheel_speeds_rad_s, heartbeat))

    def cycle(self, wheel_speeds_rad_s: ArrayLike, heartbeat: int | None = None) -> ct.BoardState:
        """One poll cycle: write the goals with the heartbeat, then read the board's state.

        Args:
            wheel_speeds_rad_s: Shape (4,): FL, FR, RL, RR, rad/s.
            heartbeat: Counter to send; None: one more than the last one this client sent.
        """
        if heartbeat is None:
            heartbeat = self._heartbeat + 1
        self._heartbeat = heartbeat & 0xFFFFFFFF
        self.write_goals(wheel_speeds_rad_s, heartbeat)
        return self.read_state()

    def set_torque(self, enabled: bool) -> None:
        """Switch the wheel servos' torque on or off (on also clears a latched fault)."""
        self.write(
            ct.FIELD["torque_enable"].address, ct.encode_field("torque_enable", int(enabled))
        )

    def set_cmd_timeout_ms(self, timeout_ms: int) -> None:
        """Set the board's command time-out (20..10000 ms)."""
        data = ct.encode_field("cmd_timeout_ms", int(timeout_ms))
        self.write(ct.FIELD["cmd_timeout_ms"].address, data)

    def read_field(self, name: str) -> int | tuple[int | float, ...]:
        """Read one named field: an int for a scalar, a tuple for an array."""
        field = ct.FIELD[name]
        values = struct.unpack(f"<{field.count}{field.fmt}", self.read(field.address, field.size))
        return int(values[0]) if field.count == 1 else tuple(values)


__all__ = ["LinkStats", "OpenCR", "PingInfo", "SerialPort", "open_serial"]
