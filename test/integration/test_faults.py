"""Faults: a node killed mid-run, a node restarted, and signals to the runner and the recorder.

Every node is its console script in a real process, inside a namespace of its own with loopback
only (no other graph on the machine can reach it, whatever its ROS_DOMAIN_ID). The sim runs paced
at real time: a time-out is about wall time passing while a peer is gone.

The serial link's faults (port unplugged and replugged, the board's own time-out when the Pi goes
silent) are tested in test_hil_drive.py and test_hil_faults.py against virtual_opencr.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")

from helpers.netns import HELPER, Graph, Host, bag_series, lone_host, netns_available, report
from rosbags.highlevel import AnyReader

_WHY_NOT = netns_available()
pytestmark = pytest.mark.skipif(_WHY_NOT is not None, reason=_WHY_NOT or "")

CMD_TIMEOUT_S = 0.5  # mecanum_drive's and the sim's default
STOPPED_M_S = 0.01
CIRCLE = {
    "trajectory": "circle",
    "circle_radius": 0.2,
    "ramp_time": 0.5,
    "odom_topic": "/ground_truth/odom",
    "start_delay": 1.0,
    "exit_when_done": True,
    "use_sim_time": True,
}
SEED = 7
MOMENTS = 5


def _domain(offset: int) -> int:
    return (int(os.environ.get("ROS_DOMAIN_ID", "0")) + offset) % 102


@pytest.fixture(scope="module")
def host() -> Iterator[Host]:
    with lone_host(os.getpid() % 200 + 20) as h:
        yield h


def _start_robot(graph: Graph, host: Host, bag: Path) -> None:
    """Recorder of what the robot does, the sim, the drive; returns once they are connected."""
    record = graph.start(
        "robot_record", "mecanum_record", "/ground_truth/odom", "/wheel_commands", "/odom",
        "-o", str(bag), "--poll-period", "0.1", host=host,
    )  # fmt: skip
    _start_sim(graph, host)
    _start_drive(graph, host)
    graph.wait_robot_ready(host)
    for topic in ("/ground_truth/odom", "/wheel_commands"):
        assert record.wait_for_log(f"recording {topic}", 10.0), record.log()


def _start_sim(graph: Graph, host: Host, name: str = "sim") -> None:
    sim = graph.start(
        name, "mecanum_sim", host=host, real_time_factor=1.0, cmd_timeout=CMD_TIMEOUT_S
    )
    assert sim.wait_for_log("rollers/wheel", 30.0), sim.log()


def _start_drive(graph: Graph, host: Host, name: str = "drive") -> object:
    return graph.start(
        name, "mecanum_drive", host=host, use_sim_time=True, cmd_timeout=CMD_TIMEOUT_S,
        command_rate=50.0,
    )  # fmt: skip


def _speed(odoms: list[object]) -> np.ndarray:
    return np.array([np.hypot(m.twist.twist.linear.x, m.twist.twist.linear.y) for m in odoms])  # type: ignore[attr-defined]


def _nonzero(commands: list[object]) -> np.ndarray:
    return np.array([not np.allclose(m.velocity, 0.0) for m in commands])  # type: ignore[attr-defined]


def test_killing_the_tracker_mid_run_zeroes_the_wheel_commands(host: Host, tmp_path: Path) -> None:
    graph = Graph(_domain(10), tmp_path)
    try:
        _start_robot(graph, host, tmp_path / "bag")
        tracker = graph.start("tracker", "trajectory_tracker", host=host, **CIRCLE)
        assert tracker.wait_for_log("started '", 40.0), tracker.log()
        time.sleep(2.0)
        killed_at = time.time()
        tracker.popen.kill()  # a crash: no last zero command
        tracker.wait(10.0)
        time.sleep(1.5)
    finally:
        graph.close()
    t, commands = bag_series(tmp_path / "bag", "/wheel_commands")
    moving = _nonzero(commands)
    assert moving[t < killed_at].any(), "the robot was never commanded"
    after = t > killed_at
    last_moving = t[after & moving]
    stop_s = (last_moving[-1] - killed_at) if last_moving.size else 0.0
    report(
        "tracker killed mid-run, wheel commands zero after",
        f"{stop_s:.2f} s (cmd_timeout {CMD_TIMEOUT_S} s)",
    )
    assert stop_s <= CMD_TIMEOUT_S + 0.3, f"wheel commands went on {stop_s:.2f} s after the kill"
    assert not moving[after & (t > killed_at + stop_s + 1e-3)].any()
    assert after.sum() > 25, "the drive stopped publishing its (zero) commands"


def test_restarting_the_drive_stops_the_robot_and_the_run_resumes(
    host: Host, tmp_path: Path
) -> None:
    graph = Graph(_domain(11), tmp_path)
    try:
        _start_robot(graph, host, tmp_path / "bag")
        tracker = graph.start("tracker", "trajectory_tracker", host=host, **CIRCLE)
        assert tracker.wait_for_log("started '", 40.0), tracker.log()
        time.sleep(1.5)
        drive = graph.processes[2]
        assert drive.name == "drive"
        killed_at = time.time()
        drive.popen.kill()
        drive.wait(10.0)
        time.sleep(1.5)
        restarted_at = time.time()
        _start_drive(graph, host, "drive_again")
        status = tracker.wait(40.0)
        sim_log = graph.processes[1].log()
    finally:
        graph.close()
    assert status == 0, tracker.log()
    assert "done 'circle'" in tracker.log(), tracker.log()
    # The sim says what it waits for, and when it has it again.
    assert "no wheel_commands for 0.5 s: wheels stopped, waiting for commands" in sim_log, sim_log
    assert "wheel_commands again: driving" in sim_log, sim_log
    t, odoms = bag_series(tmp_path / "bag", "/ground_truth/odom")
    speed = _speed(odoms)
    gap = (t > killed_at) & (t < restarted_at)
    at_rest = t[gap & (speed < STOPPED_M_S)]
    assert at_rest.size, "the robot never stopped without its drive"
    stop_s = at_rest[0] - killed_at
    moving_again = t[(t > restarted_at) & (speed > 0.05)]
    assert moving_again.size, "the robot never moved again after the drive restarted"
    resume_s = moving_again[0] - restarted_at
    report(
        "drive killed and restarted, robot at rest after",
        f"{stop_s:.2f} s (sim cmd_timeout {CMD_TIMEOUT_S} s), moving again {resume_s:.2f} s "
        "after the restart",
    )
    assert stop_s <= CMD_TIMEOUT_S + 0.8
    assert speed[gap & (t > killed_at + stop_s)].max() < 0.03


def test_restarting_the_sim_the_others_wait_say_so_and_resume(host: Host, tmp_path: Path) -> None:
    graph = Graph(_domain(12), tmp_path)
    try:
        _start_robot(graph, host, tmp_path / "bag")
        tracker = graph.start("tracker", "trajectory_tracker", host=host, **CIRCLE)
        assert tracker.wait_for_log("started '", 40.0), tracker.log()
        time.sleep(1.5)
        sim = graph.processes[1]
        assert sim.name == "sim"
        sim.popen.kill()
        sim.wait(10.0)
        time.sleep(1.5)
        restarted_at = time.time()
        _start_sim(graph, host, "sim_again")
        status = tracker.wait(40.0)
        drive_log = graph.processes[2].log()
    finally:
        graph.close()
    log = tracker.log()
    assert status == 0, log
    # The tracker's sim clock stopped with the sim; its wall-clock check says what it waits for.
    assert "no odometry on /ground_truth/odom for" in log, log
    assert "odometry on /ground_truth/odom again after" in log, log
    assert "its source restarted" in log, log  # the new sim's time starts again at 0
    assert "done 'circle'" in log, log
    assert "time did not increase" in drive_log, drive_log  # the drive restarts its odometry
    t, _ = bag_series(tmp_path / "bag", "/odom")
    back = t[t > restarted_at]
    assert back.size > 50, "the drive's odometry did not come back with the new sim"
    report(
        "sim killed and restarted, wheel odometry back after",
        f"{back[0] - restarted_at:.2f} s (from the restart, incl. the sim's start-up); run done",
    )


def _contiguous_stamps(stamps_s: np.ndarray, period_s: float) -> bool:
    steps = np.diff(stamps_s)
    return bool(steps.size) and bool(np.allclose(steps, period_s, atol=1e-6))


def test_signals_to_the_runner_at_random_moments_leave_a_readable_bag(
    host: Host, tmp_path: Path
) -> None:
    rng = random.Random(SEED)
    survived = 0
    slowest_exit_s = 0.0
    for k in range(MOMENTS):
        sig = (signal.SIGINT, signal.SIGTERM)[k % 2]
        moment_s = rng.uniform(0.2, 3.0)
        out = tmp_path / f"run{k}"
        proc = subprocess.Popen(
            ["ip", "netns", "exec", host.netns,
             str(Path(sys.executable).parent / "mecanum-bringup"), "sim", "--trajectory",
             "lemniscate", "--out", str(out), "--no-figures"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1", "ROS_DOMAIN_ID": str(_domain(20 + k))},
        )  # fmt: skip
        try:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and proc.poll() is None:
                if (out / "bag").exists():
                    break
                time.sleep(0.05)
            if not (out / "bag").exists():
                proc.kill()
                stdout, stderr = proc.communicate(timeout=30)
                pytest.fail(f"run {k}: the runner never started its bag: {stdout} {stderr}")
            time.sleep(moment_s)
            proc.send_signal(sig)
            signalled = time.monotonic()
            stdout, stderr = proc.communicate(timeout=60)
            exit_s = time.monotonic() - signalled
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        label = f"{sig.name} {moment_s:.2f} s into the bag"
        assert "Traceback" not in stderr, f"{label}: {stderr}"
        assert f"stopped by {sig.name}" in stdout, f"{label}: {stdout}"
        assert proc.returncode == 1, f"{label}: {stderr}"
        with AnyReader([out / "bag"]) as reader:
            declared = {c.topic: c.msgcount for c in reader.connections}
            read: dict[str, int] = {}
            for connection, _, _ in reader.messages():
                read[connection.topic] = read.get(connection.topic, 0) + 1
        assert read == {t: n for t, n in declared.items() if n}, label
        _, odoms = bag_series(out / "bag", "/ground_truth/odom")
        stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in odoms])
        # Lockstep at 50 Hz: every state from the first to the last is in the bag, none missing.
        assert _contiguous_stamps(stamps, 0.02), f"{label}: states missing in the bag"
        # Stopped at the signal, not at the end of the 65 s lemniscate (about 8 s of wall time).
        assert exit_s < 5.0, f"{label}: exited {exit_s:.1f} s after the signal"
        if "/trajectory/reference" in read and read["/trajectory/reference"] > 1:
            summary = json.loads((out / "summary.json").read_text())
            assert summary["interrupted"] == sig.name, label
            assert summary["tracker_state"] != "done", f"{label}: the run went on to the end"
        else:
            assert "too little data for an analysis" in stdout + stderr, label
        slowest_exit_s = max(slowest_exit_s, exit_s)
        survived += 1
    report(
        "runner SIGINT/SIGTERM at random moments, readable complete bags",
        f"{survived}/{MOMENTS} (exit {slowest_exit_s:.1f} s after the signal at worst)",
    )


def test_signals_to_the_recorder_at_random_moments_keep_every_message(
    host: Host, tmp_path: Path
) -> None:
    rng = random.Random(SEED + 1)
    kept = 0
    total = 0
    for k in range(MOMENTS):
        sig = (signal.SIGTERM, signal.SIGINT)[k % 2]
        moment_s = rng.uniform(0.1, 1.5)
        graph = Graph(_domain(30 + k), tmp_path)
        bag = tmp_path / f"bag{k}"
        try:
            recorder = graph.start(
                f"record{k}", "mecanum_record", "/seq", "-o", str(bag), "--poll-period", "0.1",
                host=host,
            )  # fmt: skip
            publisher = graph.start_command(
                f"publish{k}", [sys.executable, str(HELPER), "publish", "/seq", "500", "3.0"],
                host=host,
            )  # fmt: skip
            assert recorder.wait_for_log("recording /seq", 30.0), recorder.log()
            time.sleep(moment_s)
            status = recorder.stop(sig, timeout_s=20.0)
            publisher.wait(20.0)
        finally:
            graph.close()
        label = f"{sig.name} {moment_s:.2f} s into the stream"
        log = recorder.log()
        assert status == 0, f"{label}: {log}"
        assert "Traceback" not in log, f"{label}: {log}"
        _, messages = bag_series(bag, "/seq")
        numbers = [int(m.pose.pose.position.y) for m in messages]
        # Reliable QoS delivers in order and without gaps, so what the recorder received is a
        # prefix 0..n-1 of the stream, and the bag must hold all of it: every number, no gap,
        # and as many as the recorder counted when it closed the bag.
        assert numbers == list(range(len(numbers))), f"{label}: gaps in the bag"
        assert f": {len(numbers)} messages" in log, f"{label}: {log}"
        assert len(numbers) > 0, f"{label}: nothing recorded"
        total += len(numbers)
        kept += 1
    report(
        "mecanum_record SIGINT/SIGTERM at random moments, messages lost",
        f"0 of {total} received lost, {kept}/{MOMENTS} bags readable",
    )
