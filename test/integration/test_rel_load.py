"""Load and soak: /cmd_vel at 1 kHz into mecanum_drive, and a 10-minute recorded run.

Load: ``mecanum_drive`` runs as its own process (its console script), so the latency measured is
the real one between processes over DDS. This test publishes ``TwistStamped`` commands at 1 kHz,
each stamped with its send time (wall clock); with ``use_stamped_cmd_vel`` the drive copies the
stamp into ``/wheel_commands`` and with ``command_rate:=0`` it publishes one wheel message per
command, so the receive time minus the stamp is the command-to-wheel latency of every message.
The drive's memory (RSS from /proc) is sampled after a warm-up and at the end.

Soak: ``mecanum-bringup sim`` in lockstep at 100 Hz follows enough circle laps for 10 minutes of
simulated time (about 2 minutes of wall time). In lockstep what each node publishes is fixed by
the protocol: the simulator one /joint_states, /ground_truth/odom and /imu per step at
t = 0, dt, 2 dt, ...; the drive one /odom per state; the tracker one /cmd_vel per state (the
simulator steps only once it has the command stamped like its last state) and the drive one
/wheel_commands per command. So the published stamps are known, and the test checks that the bag
holds exactly those, per topic, and that the recorder's counts in summary.json match the bag.

Durations: ``MECANUM_LOAD_SECONDS`` (default 60) and ``MECANUM_SOAK_SIM_SECONDS`` (default 600)
shorten them for a quick local run (``bench/reliability.py --quick``).
"""

from __future__ import annotations

import json
import os
import random
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")

from geometry_msgs.msg import TwistStamped
from helpers.figures import report
from helpers.ros import ros_harness
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState

from mecanum_description.interfaces import CMD_VEL
from mecanum_trajectory.tracker import TrackerParams

BIN = Path(sys.executable).parent
LOAD_SECONDS = float(os.environ.get("MECANUM_LOAD_SECONDS", "60"))
LOAD_RATE_HZ = 1000.0
WARM_UP_S = min(5.0, LOAD_SECONDS / 4)
MAX_RSS_GROWTH_MB = 10.0
QUEUE_DEPTH = CMD_VEL.qos.depth  # of the drive's /cmd_vel subscription
MAX_P99_LATENCY_MS = 1e3 * QUEUE_DEPTH / LOAD_RATE_HZ  # the queue: beyond it commands back up
MAX_LOST_FRACTION = 5e-3  # what scheduler stalls longer than the queue may drop (CI: 26 of 60000)
MAX_SENDER_LAG_S = 0.01
SOAK_SIM_SECONDS = float(os.environ.get("MECANUM_SOAK_SIM_SECONDS", "600"))
SOAK_RATE_HZ = 100


def rss_mb(pid: int) -> float:
    """Resident set size of a process, MB (VmRSS in /proc/<pid>/status)."""
    for line in Path(f"/proc/{pid}/status").read_text(encoding="ascii").splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    msg = f"no VmRSS for process {pid}"
    raise AssertionError(msg)


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far, s (/proc/<pid>/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text(encoding="ascii").rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


STAMP_TOLERANCE_NS = 1_000
"""The drive carries a command's stamp through a float of seconds: about 0.24 us of rounding."""


def lost_commands(sent_ns: list[int], received_ns: list[int]) -> np.ndarray:
    """Indices of the sent commands whose stamp came back on no wheel command."""
    sent = np.asarray(sent_ns, dtype=np.int64)
    got = np.sort(np.asarray(received_ns, dtype=np.int64))
    if got.size == 0:
        return np.arange(sent.size)
    right = np.clip(np.searchsorted(got, sent), 0, got.size - 1)
    left = np.clip(right - 1, 0, got.size - 1)
    nearest = np.minimum(np.abs(got[right] - sent), np.abs(got[left] - sent))
    return np.flatnonzero(nearest > STAMP_TOLERANCE_NS)


def describe_gaps(sent_ns: list[int], lost: np.ndarray) -> str:
    """Where the lost commands were: how many runs of consecutive ones, the longest, when."""
    if lost.size == 0:
        return "none"
    breaks = np.flatnonzero(np.diff(lost) > 1)
    runs = np.split(lost, breaks + 1)
    longest = max(runs, key=len)
    return (
        f"{len(runs)} runs, longest {len(longest)} commands from "
        f"{(sent_ns[longest[0]] - sent_ns[0]) * 1e-9:.2f} s"
    )


def overflow_waits_ms(
    sent_ns: list[int], lost: np.ndarray, received_ns: list[int], latencies_ns: list[int]
) -> np.ndarray:
    """For each run of lost commands, the latency of the first command the drive took after it.

    The drive's ``/cmd_vel`` queue keeps the last :data:`QUEUE_DEPTH` commands (the contract's
    ``COMMANDS`` QoS): command i is dropped only when command i + depth arrives before the drive
    took i, i.e. when the drive took nothing for depth periods. The command after a lost run
    then waited about that long (0.1 s at 1 kHz): a loss with a short wait would be a real one.
    """
    if lost.size == 0:
        return np.zeros(0)
    order = np.argsort(np.asarray(received_ns, dtype=np.int64))
    got = np.asarray(received_ns, dtype=np.int64)[order]
    latency_ms = np.asarray(latencies_ns, dtype=np.float64)[order] * 1e-6
    ends = np.concatenate([lost[np.flatnonzero(np.diff(lost) > 1)], lost[-1:]])
    waits = []
    for end in ends:
        after = np.searchsorted(got, sent_ns[end] + STAMP_TOLERANCE_NS)
        waits.append(latency_ms[after] if after < got.size else np.inf)
    return np.asarray(waits)


class Publisher(threading.Thread):
    """Publishes stamped commands at ``rate_hz`` for ``seconds`` on a fixed schedule."""

    def __init__(self, pub: object, *, rate_hz: float, seconds: float) -> None:
        super().__init__(daemon=True)
        self.pub = pub
        self.period_s = 1.0 / rate_hz
        self.count = int(rate_hz * seconds)
        self.sent = 0
        self.sent_ns: list[int] = []
        self.resyncs = 0
        self.started_s = 0.0
        self.finished_s = 0.0

    def run(self) -> None:
        msg = TwistStamped()
        msg.twist.linear.x = 0.1
        self.started_s = time.monotonic()
        schedule_s = self.started_s
        for k in range(self.count):
            schedule_s += self.period_s
            delay = schedule_s - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -MAX_SENDER_LAG_S:
                # This thread was held up (a busy machine): go on at 1 kHz from now rather than
                # fire the missed commands in one burst, which no real 1 kHz source does.
                schedule_s = time.monotonic()
                self.resyncs += 1
            now_ns = time.time_ns()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now_ns, 1_000_000_000)
            msg.twist.angular.z = 0.001 * (k % 100)
            self.pub.publish(msg)  # type: ignore[attr-defined]
            self.sent_ns.append(now_ns)
            self.sent += 1
        self.finished_s = time.monotonic()


@pytest.mark.slow
@pytest.mark.timeout(120 + LOAD_SECONDS)
def test_drive_keeps_up_with_1khz_commands_with_bounded_latency_and_memory() -> None:
    suffix = f"{os.getpid()}_{random.SystemRandom().randrange(1 << 30)}"
    cmd_topic, wheel_topic = f"/cmd_vel_load_{suffix}", f"/wheel_commands_load_{suffix}"
    params = {"use_stamped_cmd_vel": "true", "command_rate": "0.0", "publish_tf": "false"}
    drive = subprocess.Popen(
        [
            str(BIN / "mecanum_drive"),
            "--ros-args",
            *[arg for k, v in params.items() for arg in ("-p", f"{k}:={v}")],
            "-r",
            f"/cmd_vel:={cmd_topic}",
            "-r",
            f"/wheel_commands:={wheel_topic}",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    latencies_ns: list[int] = []
    received_ns: list[int] = []
    try:
        with ros_harness() as h:
            probe = h.node("load_probe")

            def on_wheels(msg: JointState) -> None:
                now_ns = time.time_ns()
                stamp = msg.header.stamp
                stamp_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
                received_ns.append(stamp_ns)
                latencies_ns.append(now_ns - stamp_ns)

            probe.create_subscription(JointState, wheel_topic, on_wheels, 1000)
            pub = probe.create_publisher(TwistStamped, cmd_topic, 1000)
            # Discovery is done when a command comes back as a wheel command (stamped like it):
            # seeing the other side in the graph is not yet being matched with it, and the
            # drive's start-up probe (a zero command) comes before it takes /cmd_vel at all.
            ping = TwistStamped()
            pings: set[int] = set()
            deadline = time.monotonic() + 30.0
            while not pings.intersection(received_ns) and time.monotonic() < deadline:
                ping.header.stamp = probe.get_clock().now().to_msg()
                pings.add(ping.header.stamp.sec * 1_000_000_000 + ping.header.stamp.nanosec)
                pub.publish(ping)
                h.spin_for(0.05)
            assert latencies_ns, f"mecanum_drive did not answer within 30 s: {drive.poll()}"
            h.spin_for(0.5)
            latencies_ns.clear()
            received_ns.clear()
            sender = Publisher(pub, rate_hz=LOAD_RATE_HZ, seconds=LOAD_SECONDS)
            cpu_start_s = cpu_seconds(drive.pid)
            sender.start()
            rss_warm: float | None = None
            rss_samples: list[float] = []
            next_sample = time.monotonic() + WARM_UP_S
            while sender.is_alive():
                h.executor.spin_once(timeout_sec=0.005)
                if time.monotonic() >= next_sample:
                    rss_samples.append(rss_mb(drive.pid))
                    rss_warm = rss_warm if rss_warm is not None else rss_samples[-1]
                    next_sample += 1.0
            h.spin_until(lambda: len(latencies_ns) >= sender.sent, timeout_s=10.0)
            rss_end = rss_mb(drive.pid)
            cpu_s = cpu_seconds(drive.pid) - cpu_start_s
            assert drive.poll() is None, "mecanum_drive exited under load"
    finally:
        drive.terminate()
        try:
            _, err = drive.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            drive.kill()
            _, err = drive.communicate()
    sent, received = sender.sent, len(latencies_ns)
    rate = sent / (sender.finished_s - sender.started_s)
    ms = np.asarray(latencies_ns, dtype=np.float64) * 1e-6
    warm = ms[int(WARM_UP_S * LOAD_RATE_HZ) :] if received > WARM_UP_S * LOAD_RATE_HZ else ms
    p50, p99, worst = (float(np.percentile(warm, q)) for q in (50, 99, 100))
    assert rss_warm is not None
    growth = rss_end - rss_warm
    report(
        "load cmd_vel -> wheel_commands latency",
        f"p50 {p50:.2f} ms, p99 {p99:.2f} ms, max {worst:.1f} ms "
        f"({sent} commands at {rate:.0f} Hz for {LOAD_SECONDS:g} s, separate drive process, "
        f"sender held up {sender.resyncs} times)",
    )
    report("load messages lost", f"{sent - received} of {sent}")
    report(
        "load drive memory growth",
        f"{growth:+.2f} MB RSS after {WARM_UP_S:g} s warm-up ({rss_warm:.1f} -> {rss_end:.1f} MB, "
        f"peak {max(rss_samples):.1f} MB)",
    )
    report(
        "load drive CPU",
        f"{100 * cpu_s / LOAD_SECONDS:.0f} % of one core at {LOAD_RATE_HZ:g} commands/s",
    )
    lost = lost_commands(sender.sent_ns, received_ns)
    waits = overflow_waits_ms(sender.sent_ns, lost, received_ns, latencies_ns)
    where = f"{describe_gaps(sender.sent_ns, lost)}; waits after them {np.round(waits, 1)} ms"
    report("load commands lost to the drive's queue", f"{lost.size} of {sent} ({where})")
    assert lost.size == sent - received, f"lost {lost.size}, but {sent - received} missing"
    # A 2-core CI machine now and then stalls a process longer than the queue (0.1 s at
    # 1 kHz): the queue then drops the oldest commands, as its QoS says. Any other loss fails.
    queue_s = QUEUE_DEPTH / LOAD_RATE_HZ
    assert np.all(waits >= 0.9 * 1e3 * queue_s), (
        f"lost commands without a stall of the drive's {queue_s:g} s queue: {where}; "
        f"drive stderr:\n{err[-2000:]}"
    )
    assert lost.size <= MAX_LOST_FRACTION * sent, f"lost {lost.size} of {sent}: {where}"
    assert rate > 0.9 * LOAD_RATE_HZ, f"the test only managed {rate:.0f} commands/s"
    assert p99 < MAX_P99_LATENCY_MS, f"p99 latency {p99:.1f} ms"
    assert growth < MAX_RSS_GROWTH_MB, f"RSS grew {growth:.1f} MB"


# ---------------------------------------------------------------------------------------------
# Soak


def header_stamps_ns(reader: Reader, topic: str) -> np.ndarray:
    """Header stamps of a topic's messages, read from the CDR bytes, ns.

    Every recorded type but /trajectory/status starts with a std_msgs/Header, whose stamp is
    the first field: int32 sec and uint32 nanosec after the 4-byte CDR encapsulation header.
    Reading them raw is ~50x faster than deserializing 60 000 messages per topic.
    """
    connections = [c for c in reader.connections if c.topic == topic]
    stamps = []
    for _, _, raw in reader.messages(connections=connections):
        sec, nanosec = struct.unpack_from("<iI", raw, 4)
        stamps.append(sec * 1_000_000_000 + nanosec)
    return np.asarray(stamps, dtype=np.int64)


def soak_laps(sim_seconds: float) -> int:
    """Circle laps lasting at least ``sim_seconds``, as the tracker builds them by default."""

    def duration_s(laps: int) -> float:
        values = {"trajectory": "circle", "laps": laps}
        return TrackerParams.from_values(values).reference().duration_s

    laps = max(1, int(sim_seconds // duration_s(1)))
    while duration_s(laps) < sim_seconds:
        laps += 1
    return laps


@pytest.mark.slow
@pytest.mark.timeout(120 + SOAK_SIM_SECONDS * 2)  # the run's own bound below, plus the checks
def test_ten_minute_recorded_run_holds_every_published_message(tmp_path: Path) -> None:
    laps = soak_laps(SOAK_SIM_SECONDS)
    out = tmp_path / "soak"
    started = time.monotonic()
    done = subprocess.run(
        [
            str(BIN / "mecanum-bringup"),
            "sim",
            "--trajectory",
            "circle",
            "--laps",
            str(laps),
            "--rate",
            str(SOAK_RATE_HZ),
            "--lockstep",
            "--no-figures",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=60 + SOAK_SIM_SECONDS * 2,  # 5x real time here; 0.5x would be a hang
        check=False,
    )
    wall_s = time.monotonic() - started
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["tracker_state"] == "done"
    recorded = summary["recorded_messages"]
    dt_ns = 1_000_000_000 // SOAK_RATE_HZ
    with Reader(out / "bag") as reader:
        in_bag = {c.topic: 0 for c in reader.connections}
        for c in reader.connections:
            in_bag[c.topic] += c.msgcount
        stamps = {
            t: header_stamps_ns(reader, t)
            for t in in_bag
            if t != "/trajectory/status"  # a String: no header
        }
    assert in_bag == recorded, "the recorder's counts differ from the bag's"

    # What was published, from the lockstep protocol: one state per step from t = 0, and the
    # same state once more where its command did not come within lockstep_timeout (a stalled
    # process here; the sim says so). Such a state is answered again down the chain.
    states = stamps["/joint_states"]
    published_states = np.arange(0, int(states.max()) + 1, dt_ns, dtype=np.int64)
    values, counts = np.unique(states, return_counts=True)
    again = values[counts > 1]
    if again.size:
        assert "publishing that state again" in done.stderr, done.stderr[-3000:]
    lost: dict[str, int] = {}
    problems: list[str] = []

    def compare(topic: str, expected: np.ndarray) -> None:
        got = stamps[topic]
        missing = np.setdiff1d(expected, got).size
        # Less one per re-published state: answered again by the drive and the tracker.
        duplicates = got.size - np.unique(got).size - np.intersect1d(got, again).size
        extra = np.setdiff1d(got, expected).size + max(0, duplicates)
        lost[topic] = missing
        if missing or extra:
            problems.append(f"{topic}: {missing} published but not recorded, {extra} unexpected")

    for topic in ("/joint_states", "/ground_truth/odom", "/imu", "/odom"):
        compare(topic, published_states)
    # Every state got one command, but the last one may be unanswered (the trajectory ended).
    commands = stamps["/cmd_vel"]
    last_answered = published_states[-1] in commands
    compare("/cmd_vel", published_states if last_answered else published_states[:-1])
    # The drive's start-up probe: one zero command, stamped when it started, sent before it
    # took /cmd_vel (so answering no command); recorded when the recorder had joined by then.
    wheels = stamps["/wheel_commands"]
    first = wheels == wheels.min()
    if np.count_nonzero(first) > np.count_nonzero(commands == wheels.min()):
        stamps["/wheel_commands"] = np.delete(wheels, np.flatnonzero(first)[0])
    compare("/wheel_commands", commands)
    reference = stamps["/trajectory/reference"]
    compare("/trajectory/reference", np.arange(reference.min(), reference.max() + 1, dt_ns))
    sim_s = summary["sim_duration_s"]
    total = sum(recorded.values())
    report(
        "soak messages lost",
        f"{sum(lost.values())} of {total} recorded over {sim_s:.0f} s sim time at "
        f"{SOAK_RATE_HZ} Hz ({laps} circle laps, {wall_s:.0f} s wall, lockstep)",
    )
    report("soak recorded per topic", ", ".join(f"{t} {n}" for t, n in sorted(recorded.items())))
    report("soak states published again after a lockstep time-out", f"{again.size}")
    assert not problems, "\n".join(problems)
    assert sim_s >= 0.99 * SOAK_SIM_SECONDS
