"""Errors of the hardware link: bad bytes, a silent or vanished link, a device that says no."""

from __future__ import annotations

from mecanum_description.errors import MecanumError


class HwError(MecanumError):
    """Root of the errors raised by :mod:`mecanum_hw`."""


class ProtocolError(HwError, ValueError):
    """Bytes that are not a valid Protocol 2.0 packet, or codec arguments out of range."""


class LinkError(HwError):
    """No valid answer came back in time (after the retries), or the port failed."""


class PortLostError(LinkError):
    """The serial port cannot be opened or has vanished (USB unplugged, pty closed)."""


class DeviceError(HwError):
    """The device answered with an error in its status packet.

    Attributes:
        code: The status error number (bits 0-6 of the ERROR byte), e.g. 6 = Data Limit Error.
        code_name: The e-manual's name of that error.
        alert: Bit 7 of the ERROR byte: the device has a hardware problem.
    """

    def __init__(self, message: str, *, code: int, code_name: str, alert: bool) -> None:
        super().__init__(message)
        self.code = code
        self.code_name = code_name
        self.alert = alert
