"""The runner end to end: a real lockstep run of the whole graph, its files, determinism, Ctrl-C."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")

from rosbags.highlevel import AnyReader

from mecanum_bringup.run_plan import OdomSource, SimRunOptions
from mecanum_bringup.runner import run_sim
from mecanum_bringup.runner_cli import main

# A short circle keeps each run to a few seconds of wall time.
SHORT = {"circle_radius": 0.15, "ramp_time": 0.5}
SUMMARY_KEYS = {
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


def short_run(tmp_path: Path, name: str, odom: OdomSource = OdomSource.GROUND_TRUTH) -> dict:
    options = SimRunOptions(
        trajectory="circle", odom=odom, tracker_overrides=SHORT, start_delay_s=0.2
    )
    result = run_sim(options, tmp_path / name, show_progress=False, figures=False)
    assert result.state == "done"
    assert result.summary_path is not None
    return json.loads(result.summary_path.read_text())


def test_lockstep_run_writes_bag_summary_and_is_deterministic(tmp_path: Path) -> None:
    first = short_run(tmp_path, "a")
    assert set(first) >= SUMMARY_KEYS
    assert first["trajectory"] == "circle"
    assert first["odom_source"] == "ground-truth"
    assert 0 < first["mean_error_m"] < 0.002  # the robot really followed the circle
    assert first["wall_duration_s"] > 0
    with AnyReader([Path(first["bag"])]) as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
    for topic in ("/cmd_vel", "/wheel_commands", "/joint_states", "/odom", "/ground_truth/odom",
                  "/imu", "/trajectory/reference"):  # fmt: skip
        assert topics.get(topic, 0) > 10, topic
    second = short_run(tmp_path, "b")
    for key in ("mean_error_m", "max_error_m", "rmse_m", "cross_track_mean_m", "sim_duration_s"):
        assert second[key] == first[key], key


def test_wheel_odometry_feedback_run(tmp_path: Path) -> None:
    summary = short_run(tmp_path, "wheel", OdomSource.WHEEL)
    assert summary["odom_source"] == "wheel"
    # Calibrated wheel odometry with the gyro's heading: within the thesis's circle (Table IV).
    assert summary["mean_error_m"] < 0.00575
    assert summary["max_error_m"] < 0.01667
    # Pairing each joint state with its gyro sample keeps lockstep runs reproducible.
    again = short_run(tmp_path, "wheel-again", OdomSource.WHEEL)
    for key in ("mean_error_m", "max_error_m", "rmse_m", "sim_duration_s"):
        assert again[key] == summary[key], key


def test_existing_output_is_not_overwritten(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "bag").mkdir()
    assert main(["sim", "--trajectory", "circle", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "exists already" in err
    assert "Traceback" not in err


def test_bad_trajectory_is_one_line_and_exit_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        main(["sim", "--trajectory", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "o")])
        == 1
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error:")
    assert "missing.csv" in err[-1]


def test_sigint_mid_run_stops_and_leaves_a_readable_bag(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mecanum_bringup.runner_cli",
            "sim",
            "--trajectory",
            "lemniscate",
            "--out",
            str(out),
            "--no-figures",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (out / "bag").exists():
        time.sleep(0.1)
    time.sleep(2.0)  # well into the trajectory
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 1, stderr
    assert "stopped by SIGINT" in stdout
    assert "Traceback" not in stderr
    with AnyReader([out / "bag"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        n = sum(1 for _ in reader.messages())
    assert counts["/ground_truth/odom"] > 10
    assert n == sum(counts.values())
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] == "SIGINT"
