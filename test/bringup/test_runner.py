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


def short_run(
    tmp_path: Path, name: str, odom: OdomSource = OdomSource.GROUND_TRUTH, controller="feedback"
) -> dict:
    options = SimRunOptions(
        trajectory="circle", odom=odom, tracker_overrides=SHORT, start_delay_s=0.2,
        controller=controller,
    )  # fmt: skip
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


def test_mpc_run_reports_its_solve_times_and_is_deterministic(tmp_path: Path) -> None:
    first = short_run(tmp_path, "a", controller="mpc")
    assert first["controller"] == "mpc"
    assert 0 < first["controller_solve_p50_s"] <= first["controller_solve_p99_s"]
    assert first["controller_fallbacks"] == 0
    assert first["controller_wheel_speed_excess"] == first["controller_wheel_accel_excess"] == 0
    assert 0 < first["mean_error_m"] < 0.002
    second = short_run(tmp_path, "b", controller="mpc")
    for key in ("mean_error_m", "max_error_m", "rmse_m", "controller_steps"):
        assert second[key] == first[key], key


def _first_stamps_s(bag: Path, topics: tuple[str, ...]) -> dict[str, float]:
    """Header stamp of each topic's first message in the bag, s."""
    first: dict[str, float] = {}
    with AnyReader([bag]) as reader:
        wanted = [c for c in reader.connections if c.topic in topics]
        for connection, _, raw in reader.messages(connections=wanted):
            if connection.topic not in first:
                stamp = reader.deserialize(raw, connection.msgtype).header.stamp
                first[connection.topic] = stamp.sec + 1e-9 * stamp.nanosec
    return first


def test_wheel_odometry_feedback_run(tmp_path: Path) -> None:
    summary = short_run(tmp_path, "wheel", OdomSource.WHEEL)
    assert summary["odom_source"] == "wheel"
    # The drive answered the simulator's first state (not its start-up command): the run
    # started where the next one will (runs once started a period late under load).
    first = _first_stamps_s(Path(summary["bag"]), ("/joint_states", "/odom"))
    assert first == {"/joint_states": 0.0, "/odom": 0.0}, first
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


@pytest.mark.parametrize(("storage", "seed"), [("mcap", 5), ("sqlite3", 6)])
def test_sigkill_mid_run_leaves_a_bag_that_mecanum_analyze_reads(tmp_path, capsys, storage, seed):
    """Kill -9 at a seeded random moment: what an observer saw over 1 s before is in the bag."""
    import random  # noqa: PLC0415

    import helpers.ros as ros_helpers  # noqa: PLC0415
    from helpers.bags import independent_messages  # noqa: PLC0415
    from nav_msgs.msg import Odometry  # noqa: PLC0415
    from rclpy.qos import QoSProfile  # noqa: PLC0415

    from mecanum_bringup.analysis.cli import main as analyze_main  # noqa: PLC0415

    rng = random.Random(seed)
    out = tmp_path / "run"
    command = [sys.executable, "-m", "mecanum_bringup.runner_cli", "sim", "--trajectory"]
    command += ["lemniscate", "--laps", "5", "--out", str(out), "--no-figures"]
    command += ["--storage", storage]
    # A reliable topic (the contract's STATE QoS): what the observer got, the recorder got too.
    seen: list[tuple[float, int]] = []  # (wall time, header stamp ns) of /trajectory/reference

    def observe(msg: Odometry) -> None:
        seen.append((time.monotonic(), msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec))

    with ros_helpers.ros_harness() as h:
        h.node("observer").create_subscription(
            Odometry, "/trajectory/reference", observe, QoSProfile(depth=1000)
        )
        proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        try:
            assert h.spin_until(lambda: len(seen) > 0, 90.0), "the run never started"
            h.spin_for(rng.uniform(2.0, 5.0))
            proc.send_signal(signal.SIGKILL)
            killed_at = time.monotonic()
            proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    bag = out / "bag"
    assert not (bag / "metadata.yaml").exists()
    from helpers.bags import STORE  # noqa: PLC0415

    stamps = set()
    for _, data in independent_messages(bag)["/trajectory/reference"]:
        stamp = STORE.deserialize_cdr(data, "nav_msgs/msg/Odometry").header.stamp
        stamps.add(stamp.sec * 10**9 + stamp.nanosec)
    must_have = {s for t, s in seen if t <= killed_at - 1.0}
    assert len(must_have) > 20
    assert must_have <= stamps, f"{len(must_have - stamps)} messages lost"
    capsys.readouterr()
    assert analyze_main([str(bag), "-o", str(tmp_path / "analysis"), "--no-figures"]) == 0
    (warning,) = [line for line in capsys.readouterr().err.splitlines() if line]
    assert warning.startswith("warning:")
    assert "not closed" in warning
    assert f"mecanum_record --reindex {bag}" in warning
    summary = json.loads((tmp_path / "analysis" / "summary.json").read_text())
    assert summary["samples"] > 20
