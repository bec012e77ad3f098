"""What ``mecanum_hw`` reports about the link, the board and the servos. Pure: no message types.

The node turns :class:`DiagnosticItem` into ``diagnostic_msgs/DiagnosticStatus``; the driver
turns :func:`status_changes` into log lines.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from mecanum_hw import control_table as ct


class Level(enum.IntEnum):
    """Severity, numbered as in diagnostic_msgs/DiagnosticStatus (OK, WARN, ERROR, STALE)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


@dataclass(frozen=True)
class DiagnosticItem:
    """One diagnostic status, free of message types: name, level, message, key/value pairs."""

    name: str
    level: Level
    message: str
    values: tuple[tuple[str, str], ...] = ()


STATUS_TEXT = {
    ct.BoardStatus.TORQUE_ENABLED: ("torque on", "torque off"),
    ct.BoardStatus.CMD_TIMEOUT: ("command time-out: wheels stopped", "commands flowing again"),
    ct.BoardStatus.LOW_BATTERY: ("low battery: wheels stopped, torque off", "battery ok"),
    ct.BoardStatus.SERVO_HW_ERROR: ("servo hardware error", "servo hardware error cleared"),
    ct.BoardStatus.SERVO_COMM_ERROR: ("servo bus communication error", "servo bus ok"),
    ct.BoardStatus.IMU_ERROR: ("IMU error", "IMU ok"),
}
"""For each status bit: the words when it is set, and when it clears."""

PROBLEM_BITS = (
    ct.BoardStatus.CMD_TIMEOUT
    | ct.BoardStatus.LOW_BATTERY
    | ct.BoardStatus.SERVO_HW_ERROR
    | ct.BoardStatus.SERVO_COMM_ERROR
    | ct.BoardStatus.IMU_ERROR
)
"""Status bits that mean something is wrong (a time-out only warns; the others are errors)."""

_SERVO_ERROR_BITS = (
    (0x01, "input voltage error"),
    (0x04, "overheating"),
    (0x08, "motor encoder error"),
    (0x10, "electrical shock"),
    (0x20, "overload"),
)


def servo_error_text(error: int) -> str:
    """Words for an XL430 Hardware Error Status byte (register 70)."""
    if not error:
        return "ok"
    words = [text for bit, text in _SERVO_ERROR_BITS if error & bit]
    unknown = error & ~sum(bit for bit, _ in _SERVO_ERROR_BITS)
    if unknown:
        words.append(f"unknown bits 0x{unknown:02X}")
    return ", ".join(words)


def status_changes(
    previous: ct.BoardStatus | None, state: ct.BoardState
) -> list[tuple[Level, str]]:
    """The status bits that changed since ``previous`` (None: just connected), as log lines."""
    if previous == state.status:
        return []
    changed = state.status if previous is None else state.status ^ previous
    out = []
    for flag in ct.BoardStatus:
        if not flag & changed:
            continue
        on = bool(state.status & flag)
        if flag is ct.BoardStatus.TORQUE_ENABLED:
            level = Level.OK
        elif flag is ct.BoardStatus.CMD_TIMEOUT:
            level = Level.WARN if on else Level.OK
        else:
            level = Level.ERROR if on else Level.OK
        # On connecting, the board has usually timed out waiting for us: not news.
        quiet_at_start = level is not Level.ERROR and flag is not ct.BoardStatus.TORQUE_ENABLED
        if previous is None and quiet_at_start:
            continue
        text = STATUS_TEXT[flag][0 if on else 1]
        if flag is ct.BoardStatus.LOW_BATTERY:
            text += f" ({state.battery_v:.2f} V)"
        out.append((level, f"board: {text}"))
    return out


def link_item(port: str, problem: str | None, counts: Mapping[str, int]) -> DiagnosticItem:
    """The link's status: connected (``problem`` None) or why not, with its counters."""
    values = (("port", port), *((key, str(value)) for key, value in counts.items()))
    if problem is None:
        return DiagnosticItem("mecanum_hw: link", Level.OK, "connected", values)
    return DiagnosticItem("mecanum_hw: link", Level.ERROR, f"not connected: {problem}", values)


def board_items(state: ct.BoardState | None, joint_names: Sequence[str]) -> list[DiagnosticItem]:
    """The board's status bits and battery, then one item per wheel servo."""
    if state is None:
        return [DiagnosticItem("mecanum_hw: board", Level.STALE, "no state")]
    status = state.status
    problems = [STATUS_TEXT[f][0] for f in ct.BoardStatus if f & status & PROBLEM_BITS]
    if not status & ct.BoardStatus.TORQUE_ENABLED:
        problems.append("torque off")
    level = Level.WARN if problems else Level.OK
    if status & PROBLEM_BITS & ~ct.BoardStatus.CMD_TIMEOUT:
        level = Level.ERROR
    values = (
        ("board_status", f"0x{int(status):04X}"),
        ("battery_v", f"{state.battery_v:.3f}"),
        ("millis", str(state.millis_ms)),
        ("heartbeat_echo", str(state.heartbeat_echo)),
        ("board_bad_frames", str(state.bad_frame_count)),
        ("board_timeouts", str(state.timeout_count)),
    )
    items = [DiagnosticItem("mecanum_hw: board", level, "; ".join(problems) or "ok", values)]
    for name, error in zip(joint_names, state.hw_error_status, strict=True):
        items.append(
            DiagnosticItem(
                f"mecanum_hw: servo {name}",
                Level.ERROR if error else Level.OK,
                servo_error_text(error),
                (("hardware_error_status", f"0x{error:02X}"),),
            )
        )
    return items
