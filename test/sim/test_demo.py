"""``python -m mecanum_sim``: the demo drives the robot and compares with the kinematics."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from mecanum_sim.__main__ import main


def test_demo_drives_forward_like_the_kinematics_say() -> None:
    out = io.StringIO()
    assert main(["--twist", "0.2", "0", "0", "--seconds", "1.0"], out=out) == 0
    lines = out.getvalue().splitlines()
    simulated = next(line for line in lines if "simulated" in line).split()
    predicted = next(line for line in lines if "kinematics" in line).split()
    assert float(predicted[2]) == pytest.approx(0.2)
    # One second from rest: the spin-up costs a few mm, no more.
    assert float(simulated[2]) == pytest.approx(0.2, abs=0.01)


def test_demo_renders_a_png(tmp_path: Path) -> None:
    target = tmp_path / "robot.png"
    assert main(["--seconds", "0.2", "--render", str(target)], out=io.StringIO()) == 0
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_demo_bad_input_is_one_line_and_exit_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["--config", str(tmp_path / "missing.yaml")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: cannot read robot config") and len(err.splitlines()) == 1
    with pytest.raises(SystemExit):
        main(["--seconds", "-1"])
