"""``mecanum-bringup doctor``: the checks a builder needs before the first run.

No rclpy: talks to the OpenCR through :mod:`mecanum_hw.opencr`. Each check gives a one-line
verdict and, when it fails, the fix. What the board's control table does not report (each
servo's own ID, model and firmware: the board addresses them itself) is said so, not guessed.
"""

from __future__ import annotations

import grp
import os
import time
from dataclasses import dataclass
from pathlib import Path

from mecanum_hw import control_table as ct
from mecanum_hw.errors import HwError
from mecanum_hw.opencr import OpenCR, open_serial

STARTUP_WAIT_S = 8.0
"""Longest wait for the board to finish starting (servo port, gyro calibration), s."""
HEARTBEAT_MAX_AGE_S = 0.2
"""The heartbeat echo must come back within this, s."""


@dataclass(frozen=True)
class Check:
    """One check: its name, whether it passed, a one-line verdict and the fix."""

    name: str
    ok: bool
    verdict: str
    fix: str = ""

    def line(self) -> str:
        """The printed line."""
        mark = "ok  " if self.ok else "FAIL"
        return f"[{mark}] {self.name}: {self.verdict}" + (f"; fix: {self.fix}" if self.fix else "")


def check_port(port: str) -> Check:
    """The port exists and this user may open it."""
    path = Path(port)
    if not path.exists():
        return Check(
            "serial port",
            False,
            f"{port} does not exist",
            "plug in the OpenCR's USB cable; install mecanum_bringup/deploy/99-opencr.rules "
            "for /dev/opencr (docs/boot.md)",
        )
    if not os.access(path, os.R_OK | os.W_OK):
        try:
            group = grp.getgrgid(path.stat().st_gid).gr_name
        except KeyError:
            group = str(path.stat().st_gid)
        return Check(
            "serial port",
            False,
            f"{port} is not readable and writable by this user",
            f"sudo usermod -aG {group} $USER, then log in again",
        )
    return Check("serial port", True, f"{port} present and permitted")


def run_doctor(port: str, *, low_battery_margin_v: float = 0.3) -> list[Check]:
    """All checks, in order; later ones are skipped (and fail) when the board cannot be reached."""
    checks = [check_port(port)]
    if not checks[0].ok:
        return checks
    try:
        board = OpenCR(open_serial(port), response_timeout_s=0.05, retries=3)
    except HwError as err:
        checks.append(Check("board", False, f"cannot open {port}: {err}", "re-plug the board"))
        return checks
    try:
        checks.extend(_board_checks(board, low_battery_margin_v))
    except HwError as err:
        checks.append(
            Check(
                "board",
                False,
                f"no answer on {port}: {err}",
                "flash the mecanum firmware (firmware/README.md); check the port is the OpenCR's",
            )
        )
    finally:
        board.close()
    return checks


def _board_checks(board: OpenCR, margin_v: float) -> list[Check]:
    checks: list[Check] = []
    info = board.ping()
    good = info.model_number == ct.MODEL_NUMBER and info.firmware_version == ct.FIRMWARE_VERSION
    checks.append(
        Check(
            "board",
            good,
            f"model 0x{info.model_number:04X}, firmware {info.firmware_version}"
            + ("" if good else f" (expected 0x{ct.MODEL_NUMBER:04X}, {ct.FIRMWARE_VERSION})"),
            "" if good else "flash this release's firmware (firmware/README.md)",
        )
    )
    deadline = time.monotonic() + STARTUP_WAIT_S
    state = board.cycle([0.0] * 4)
    while state.status & ct.BoardStatus.STARTING and time.monotonic() < deadline:
        time.sleep(0.05)
        state = board.cycle([0.0] * 4)
    for _ in range(5):  # a few cycles so the board's servo reads are current
        time.sleep(0.02)
        state = board.cycle([0.0] * 4)
    dead = [
        n
        for n, s in zip(("FL", "FR", "RL", "RR"), state.wheel_state, strict=True)
        if s & ct.WheelState.DEAD
    ]
    checks.append(
        Check(
            "servos",
            not dead,
            "all four answer (IDs, model and firmware of each servo are not in the board's "
            "control table: not checked)"
            if not dead
            else f"no answer from {', '.join(dead)}",
            ""
            if not dead
            else "check that servo's cable and ID (DYNAMIXEL Wizard; firmware/README.md)",
        )
    )
    low_v = int.from_bytes(board.read(ct.FIELD["low_battery_mv"].address, 2), "little") * 1e-3
    battery_ok = (
        state.battery_v >= low_v + margin_v and not state.status & ct.BoardStatus.LOW_BATTERY
    )
    checks.append(
        Check(
            "battery",
            battery_ok,
            f"{state.battery_v:.2f} V (low-battery cut-off {low_v:.2f} V)",
            "" if battery_ok else "charge the battery",
        )
    )
    imu_ok = not state.status & (ct.BoardStatus.IMU_ERROR | ct.BoardStatus.STARTING)
    checks.append(
        Check(
            "IMU",
            imu_ok,
            "connected and calibrated"
            if imu_ok
            else "the board reports an IMU error or is still calibrating",
            "" if imu_ok else "keep the robot still at power-up; reset the board",
        )
    )
    sent = int(time.monotonic() * 1000) & 0x7FFFFFFF
    t0 = time.monotonic()
    state = board.cycle([0.0] * 4, heartbeat=sent)
    age_s = time.monotonic() - t0
    beat_ok = state.heartbeat_echo == sent and age_s <= HEARTBEAT_MAX_AGE_S
    checks.append(
        Check(
            "heartbeat",
            beat_ok,
            f"echoed after {age_s * 1000:.0f} ms"
            if beat_ok
            else f"echo {state.heartbeat_echo} for {sent}",
            "" if beat_ok else "the link drops packets: another USB cable or port",
        )
    )
    return checks


__all__ = ["Check", "check_port", "run_doctor"]
