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
    ct.BoardStatus.STARTING: (
        "starting (servo port, IMU calibration): wheels held still",
        "start-up done",
    ),
    ct.BoardStatus.SERVO_TORQUE_LOST: (
        "a servo lost torque or its bus watchdog fired: torque off; /motor_power true re-arms",
        "servo torque fault cleared",
    ),
}
"""For each status bit: the words when it is set, and when it clears."""

PROBLEM_BITS = (
    ct.BoardStatus.CMD_TIMEOUT
    | ct.BoardStatus.LOW_BATTERY
    | ct.BoardStatus.SERVO_HW_ERROR
    | ct.BoardStatus.SERVO_COMM_ERROR
    | ct.BoardStatus.IMU_ERROR
    | ct.BoardStatus.STARTING
    | ct.BoardStatus.SERVO_TORQUE_LOST
)
"""Status bits that mean something is wrong (time-out and start-up warn; the others are errors)."""

WARN_BITS = ct.BoardStatus.CMD_TIMEOUT | ct.BoardStatus.STARTING
"""Problem bits that are warnings, not errors."""

_WHEEL_STATE_TEXT = (
    (ct.WheelState.DEAD, "not answering"),
    (ct.WheelState.TORQUE_LOST, "torque lost (read back off)"),
    (ct.WheelState.WATCHDOG_FIRED, "bus watchdog fired (goals refused)"),
    (ct.WheelState.ALERT, "alert bit set"),
)
_WHEEL_ERROR_BITS = ct.WheelState.DEAD | ct.WheelState.TORQUE_LOST | ct.WheelState.WATCHDOG_FIRED


def wheel_state_text(state: int) -> str:
    """Words for a ``wheel_state`` byte ("ok" when no bit is set)."""
    words = [text for bit, text in _WHEEL_STATE_TEXT if state & bit]
    if state & ct.WheelState.MISSED and not state & ct.WheelState.DEAD:
        words.append("missed the last read")
    return ", ".join(words) or "ok"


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
        elif flag in WARN_BITS:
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
    if status & PROBLEM_BITS & ~WARN_BITS:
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
    wheels = zip(joint_names, state.hw_error_status, state.wheel_state, strict=True)
    for name, error, wheel in wheels:
        words = [w for w in (wheel_state_text(wheel), servo_error_text(error)) if w != "ok"]
        if wheel & _WHEEL_ERROR_BITS or error:
            wheel_level = Level.ERROR
        elif wheel:
            wheel_level = Level.WARN
        else:
            wheel_level = Level.OK
        items.append(
            DiagnosticItem(
                f"mecanum_hw: servo {name}",
                wheel_level,
                "; ".join(words) or "ok",
                (
                    ("hardware_error_status", f"0x{error:02X}"),
                    ("wheel_state", f"0x{wheel:02X}"),
                ),
            )
        )
    return items
