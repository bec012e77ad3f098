"""mecanum-analyze: the command line (mecanum_bringup.analysis.cli)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from helpers.bags import (
    circle_run_bag,
    write_bag,
)

from mecanum_bringup.analyze import analyze_bag, main
from mecanum_bringup.errors import AnalysisError


def test_cli_several_bags_and_thesis_table(tmp_path, capsys):
    a = circle_run_bag(tmp_path / "a")
    b = circle_run_bag(tmp_path / "b", offset=lambda t: (0.0, 0.02))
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
    missing = circle_run_bag(tmp_path / "missing", actual_topic="/imu_not_odom")
    empty = write_bag(tmp_path / "empty", [])
    truncated = circle_run_bag(tmp_path / "truncated")
    mcap = truncated / "truncated.mcap"
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    apart = circle_run_bag(tmp_path / "apart", actual_shift_s=100.0)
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
    good = circle_run_bag(tmp_path / "good")
    empty = write_bag(tmp_path / "empty", [])
    done = _cli(str(good), str(empty), "-o", str(tmp_path / "o"), "--no-figures")
    assert done.returncode == 1
    assert done.stderr.strip() == f"error: {empty}: bag is empty (no messages)"
    assert "/ground_truth/odom" in done.stdout


def test_analysis_needs_no_ros(tmp_path):
    bag = circle_run_bag(tmp_path / "bag")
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
