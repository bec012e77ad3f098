"""``mecanum-bringup doctor`` against the firmware's virtual_opencr on a pty, faults injected."""

from __future__ import annotations

import os
import signal
import stat
from pathlib import Path

import pytest
from helpers.virtual_opencr import VirtualOpenCR

from mecanum_bringup.doctor import check_port
from mecanum_bringup.runner_cli import main


def _doctor(port: str, capsys: pytest.CaptureFixture[str]) -> tuple[int, dict[str, str]]:
    rc = main(["doctor", "--port", port])
    lines = capsys.readouterr().out.splitlines()
    return rc, {line.split("] ", 1)[1].split(":", 1)[0]: line for line in lines}


def _run(args: tuple[str, ...], capsys: pytest.CaptureFixture[str]) -> tuple[int, dict[str, str]]:
    board = VirtualOpenCR(*args)
    try:
        return _doctor(board.path, capsys)
    finally:
        board.stop()


def test_healthy_robot_passes_every_check(capsys: pytest.CaptureFixture[str]) -> None:
    rc, lines = _run((), capsys)
    assert rc == 0, lines
    assert set(lines) == {"serial port", "board", "servos", "battery", "IMU", "heartbeat"}
    assert all(line.startswith("[ok  ]") for line in lines.values())
    assert "model 0x4D43, firmware 2" in lines["board"]
    assert "11.10 V" in lines["battery"]


def test_no_port(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    rc, lines = _doctor(str(tmp_path / "opencr"), capsys)
    assert rc == 1
    assert lines["serial port"].startswith("[FAIL]")
    assert "99-opencr.rules" in lines["serial port"]


def test_port_not_permitted(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    port = tmp_path / "ttyACM0"
    port.write_bytes(b"")
    port.chmod(stat.S_IRUSR)
    if os.geteuid() == 0:  # root may open anything: answer as os.access does for a user
        monkeypatch.setattr("mecanum_bringup.doctor.os.access", lambda _p, _m: False)
    check = check_port(str(port))
    assert not check.ok
    assert "usermod -aG" in check.fix


def test_board_that_does_not_answer(capsys: pytest.CaptureFixture[str]) -> None:
    board = VirtualOpenCR()
    try:
        board.signal(signal.SIGUSR1)  # stop answering
        rc, lines = _doctor(board.path, capsys)
    finally:
        board.stop()
    assert rc == 1
    assert lines["board"].startswith("[FAIL]")
    assert "flash the mecanum firmware" in lines["board"]


def test_missing_servo(capsys: pytest.CaptureFixture[str]) -> None:
    rc, lines = _run(("--servo-dead-after", "2:0"), capsys)
    assert rc == 1
    assert lines["servos"].startswith("[FAIL]")
    assert "no answer from RL" in lines["servos"]
    assert lines["battery"].startswith("[ok  ]")


def test_low_battery(capsys: pytest.CaptureFixture[str]) -> None:
    rc, lines = _run(("--battery-mv", "9800"), capsys)
    assert rc == 1
    assert lines["battery"].startswith("[FAIL]")
    assert "9.80 V" in lines["battery"]
    assert "charge the battery" in lines["battery"]
    assert lines["servos"].startswith("[ok  ]")
