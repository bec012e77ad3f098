"""The kinematics self-check command a builder runs first on a real robot."""

from __future__ import annotations

import io
import subprocess
import sys

from mecanum_kinematics.__main__ import main


def test_table_lists_basic_motions_with_wheel_signs() -> None:
    out = io.StringIO()
    assert main([], out=out) == 0
    text = out.getvalue()
    rows = {line.split("  ")[0].strip(): line for line in text.splitlines() if line[:1].isalpha()}
    assert "FL" in text and "RR" in text
    forward = rows["forward"].split()[-4:]
    assert all(v.startswith("+") for v in forward)
    strafe = rows["strafe left"].split()[-4:]
    assert [v[0] for v in strafe] == ["-", "+", "+", "-"]
    rotate = rows["rotate left (ccw)"].split()[-4:]
    assert [v[0] for v in rotate] == ["-", "+", "-", "+"]


def test_runs_as_a_module_and_rejects_bad_geometry() -> None:
    ok = subprocess.run(
        [sys.executable, "-m", "mecanum_kinematics"], capture_output=True, text=True, check=False
    )
    assert ok.returncode == 0
    assert "diagonal" in ok.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "mecanum_kinematics", "--wheel-radius", "-1"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert bad.returncode == 1
    assert bad.stderr.strip().startswith("error:")
    assert "wheel_radius" in bad.stderr
    assert "Traceback" not in bad.stderr
