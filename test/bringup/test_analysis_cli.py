"""mecanum-analyze: the command line (mecanum_bringup.analysis.cli)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from helpers.bags import (
    ODOM,
    circle,
    odom_msg,
    status_msg,
    twist_msg,
    twist_stamped_msg,
    write_bag,
)

from mecanum_bringup.analyze import analyze_bag, main
from mecanum_bringup.errors import AnalysisError

T0_NS = 50 * 1_000_000_000
REQUIRED_KEYS = {
    "trajectory",
    "heading",
    "odom_source",
    "sim_duration_s",
    "wall_duration_s",
    "mean_error_m",
    "max_error_m",
    "rmse_m",
    "cross_track_mean_m",
    "bag",
}


def _run_bag(
    path: Path,
    *,
    seconds: float = 20.0,
    offset=lambda t: (0.01, 0.0),
    actual_topic: str = "/ground_truth/odom",
    actual_rate_hz: float = 200.0,
    actual_shift_s: float = 0.0,
    lap_s: float | None = None,
    laps: int | None = None,
    stamped_cmd: bool = False,
    storage: str = "mcap",
) -> Path:
    """A circle at 50 Hz on the reference; the actual pose = reference + offset(t), at its rate."""
    msgs = []
    for i in range(int(seconds * 50) + 1):
        t = i / 50
        x, y, yaw = circle(t)
        t_ns = T0_NS + round(t * 1e9)
        msgs.append(
            ("/trajectory/reference", ODOM, t_ns, odom_msg(t_ns, x, y, yaw, v=(0.6, 0, 0.6)))
        )
        cmd_type = "geometry_msgs/msg/TwistStamped" if stamped_cmd else "geometry_msgs/msg/Twist"
        cmd = twist_stamped_msg(t_ns, 0.5, 0.1, 0.6) if stamped_cmd else twist_msg(0.5, 0.1, 0.6)
        msgs.append(("/cmd_vel", cmd_type, t_ns, cmd))
        if i % 25 == 0:
            status = {"state": "running", "t_s": t, "trajectory": "circle", "heading": "tangent"}
            if lap_s is not None:
                status.update(lap_duration_s=lap_s, laps=laps, lap=int(t // lap_s) + 1)
            msgs.append(("/trajectory/status", "std_msgs/msg/String", t_ns, status_msg(**status)))
    for i in range(int(seconds * actual_rate_hz) + 1):
        t = i / actual_rate_hz + actual_shift_s
        x, y, yaw = circle(t)
        dx, dy = offset(t)
        t_ns = T0_NS + round(t * 1e9)
        msgs.append(
            (actual_topic, ODOM, t_ns, odom_msg(t_ns, x + dx, y + dy, yaw, v=(0.61, 0, 0.6)))
        )
    msgs.sort(key=lambda m: m[2])
    return write_bag(path, msgs, storage=storage)


def test_cli_several_bags_and_thesis_table(tmp_path, capsys):
    a = _run_bag(tmp_path / "a")
    b = _run_bag(tmp_path / "b", offset=lambda t: (0.0, 0.02))
    assert main([str(a), str(b), "-o", str(tmp_path / "out"), "--thesis", "--no-figures"]) == 0
    text = capsys.readouterr().out
    rows = {line.split("  ")[0].strip(): re.split(r"\s{2,}", line) for line in text.splitlines()}
    assert rows["thesis Table II"][1:4] == ["lemniscate", "0.5343", "1.202"]
    assert rows["thesis Table III"][1:4] == ["square", "2.551", "4.599"]
    assert rows["thesis Table IV"][1:4] == ["circle", "0.575", "1.667"]
    assert (tmp_path / "out" / "a" / "summary.json").exists()
    assert (tmp_path / "out" / "b" / "summary.json").exists()
    comparison = (tmp_path / "out" / "comparison.csv").read_text().splitlines()
    assert len(comparison) == 3
    # run, trajectory, actual, samples, duration, mean [cm]
    assert rows["a"][1:6] == ["circle (tangent)", "/ground_truth/odom", "1001", "20.0", "1"]
    assert rows["b"][5] == "2"


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mecanum_bringup.analyze", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def _assert_one_line_error(done: subprocess.CompletedProcess[str], bag: Path, problem: str) -> None:
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"error: {bag}: ")
    assert problem in lines[0]
    assert "Traceback" not in done.stderr


def test_error_cases_give_one_line_and_exit_1(tmp_path):
    missing = _run_bag(tmp_path / "missing", actual_topic="/imu_not_odom")
    empty = write_bag(tmp_path / "empty", [])
    truncated = _run_bag(tmp_path / "truncated")
    mcap = truncated / "truncated.mcap"
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    apart = _run_bag(tmp_path / "apart", actual_shift_s=100.0)
    cases = [
        (missing, "no messages on /odom"),
        (empty, "bag is empty"),
        (truncated, "truncated or corrupt"),
        (apart, "no overlap in time"),
        (tmp_path / "nowhere", "no such bag"),
    ]
    for bag, problem in cases:
        _assert_one_line_error(
            _cli(str(bag), "-o", str(tmp_path / "o"), "--no-figures"), bag, problem
        )
    with pytest.raises(AnalysisError, match="no overlap"):
        analyze_bag(apart)


def test_one_bad_bag_among_good_ones_still_reports_the_good(tmp_path):
    good = _run_bag(tmp_path / "good")
    empty = write_bag(tmp_path / "empty", [])
    done = _cli(str(good), str(empty), "-o", str(tmp_path / "o"), "--no-figures")
    assert done.returncode == 1
    assert done.stderr.strip() == f"error: {empty}: bag is empty (no messages)"
    assert "/ground_truth/odom" in done.stdout


def test_analysis_needs_no_ros(tmp_path):
    bag = _run_bag(tmp_path / "bag")
    code = (
        "import sys\n"
        "from mecanum_bringup.analyze import main\n"
        f"assert main([{str(bag)!r}, '-o', {str(tmp_path / 'out')!r}]) == 0\n"
        "loaded = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py')]\n"
        "assert not loaded, loaded\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "out" / "xy.png").exists()
    help_text = _cli("--help")
    assert help_text.returncode == 0
    assert "--actual" in help_text.stdout and "--thesis" in help_text.stdout
