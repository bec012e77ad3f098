"""Bad input from outside: absurd /cmd_vel values, serial garbage, broken files.

* Thousands of random ``/cmd_vel`` messages (NaN, inf, 1e308, subnormals, huge angular speeds,
  ordinary values) go through the live ``mecanum_drive`` node over DDS: every wheel command that
  comes out is finite and within the limits; a command is refused exactly when it is not finite or
  absurdly large (no wheel message), and a refused command does not stop the node.
* ``virtual_opencr`` (the firmware on the host) gets frames with a broken CRC, an impossible
  length or bytes that stop mid-frame, written straight to its pty: each one is counted in its
  ``bad_frame_count`` register (address 160), exactly; then kilobytes of random bytes: it neither
  crashes nor hangs, and a valid ping is answered after every burst.
* Corrupt or truncated bags (``mecanum-analyze``), waypoint files with missing columns or
  non-numbers (``mecanum-bringup sim --trajectory``, ``trajectory_tracker``), robot YAMLs with a
  missing field (``mecanum-bringup sim --config``, ``mecanum_sim -p config_file:=``): one line
  ``error: ...`` naming the file, exit status 1, no traceback.

Covered elsewhere and not repeated here: the firmware parser under libFuzzer
(test/firmware/test_fuzz.py), the Python codec under hypothesis
(test/hw/test_protocol.py), the pure drive core's limits (test/kinematics/test_drive.py),
the robot YAML's field checks (test/bringup/test_robot_config.py).
"""

from __future__ import annotations

import json
import math
import os
import random
import struct
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")

import serial
from geometry_msgs.msg import TwistStamped
from helpers.bags import odom_msg, write_bag
from helpers.figures import report
from helpers.ros import RosHarness, ros_harness
from helpers.virtual_opencr import VirtualOpenCR
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from mecanum_description.robot import DEFAULT_ROBOT_CONFIG
from mecanum_hw import protocol
from mecanum_kinematics.drive import DriveConfig
from mecanum_kinematics.drive_node import MecanumDriveNode
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.ros_convert import seconds_to_stamp, stamp_to_seconds

BIN = Path(sys.executable).parent
LIMITS = DriveConfig.for_geometry(MecanumGeometry(0.04, 0.10, 0.12))
BATCH = 8  # below the drive's queue depth (10): a burst is never dropped by DDS history
BATCHES = 1000  # x BATCH = 8000 messages
SUFFIX = f"{os.getpid()}_{random.SystemRandom().randrange(1 << 30)}"
CMD, WHEELS = f"/cmd_vel_rel_{SUFFIX}", f"/wheel_commands_rel_{SUFFIX}"

# ---------------------------------------------------------------------------------------------
# /cmd_vel through the live mecanum_drive node

SPECIAL = [
    math.nan,
    -math.nan,
    math.inf,
    -math.inf,
    1e308,
    -1e308,
    sys.float_info.max,
    5e-324,
    -5e-324,
    2.2e-308,
    0.0,
    -0.0,
    1e3,
    -1e3,
    1e3 * (1 + 1e-15),
    1e6,
    -1e6,
    50.0,
    -50.0,
]
component = st.one_of(
    st.sampled_from(SPECIAL),
    st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True),
    st.floats(min_value=-1e4, max_value=1e4),
    st.floats(min_value=-1.0, max_value=1.0),
)
twist3 = st.tuples(component, component, component)


def expected_refused(values: Sequence[float]) -> bool:
    """The documented rule: not finite, or a component above ``max_abs_component``."""
    return not all(math.isfinite(v) for v in values) or max(abs(v) for v in values) > (
        LIMITS.max_abs_component
    )


class DriveProbe:
    """Publishes stamped commands; collects /wheel_commands keyed by the stamp they answer."""

    def __init__(self, h: RosHarness) -> None:
        self.node = h.node("bad_cmd_probe")
        self.answers: dict[int, list[float]] = {}
        self.node.create_subscription(JointState, WHEELS, self._on_wheels, 10_000)
        self.pub = self.node.create_publisher(TwistStamped, CMD, 10)
        self.sequence = 0

    def _on_wheels(self, msg: JointState) -> None:
        self.answers[round(stamp_to_seconds(msg.header.stamp) * 1e3)] = list(msg.velocity)

    def send(self, values: Sequence[float]) -> int:
        """Publish one command stamped with a fresh sequence number (ms); return the number."""
        self.sequence += 1
        msg = TwistStamped()
        msg.header.stamp = seconds_to_stamp(self.sequence * 1e-3)
        msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z = (float(v) for v in values)
        self.pub.publish(msg)
        return self.sequence


def within_limits(wheels: Sequence[float]) -> str | None:
    """None when the wheel speeds are finite and within every limit, else what is wrong."""
    w = np.asarray(wheels, dtype=np.float64)
    if w.shape != (4,) or not np.all(np.isfinite(w)):
        return f"not 4 finite speeds: {wheels}"
    c = LIMITS
    if np.max(np.abs(w)) > c.max_wheel_speed_rad_s:
        return f"wheel speed above {c.max_wheel_speed_rad_s}: {wheels}"
    vx, vy, wz = c.geometry.twist_from_wheel_speeds(w)
    if math.hypot(vx, vy) > c.max_linear_speed_m_s * (1 + 1e-9):
        return f"linear speed {math.hypot(vx, vy)} above {c.max_linear_speed_m_s}"
    if abs(wz) > c.max_angular_speed_rad_s * (1 + 1e-9):
        return f"angular speed {wz} above {c.max_angular_speed_rad_s}"
    return None


def test_random_cmd_vel_through_the_live_drive_gives_only_finite_limited_wheel_commands() -> None:
    tried = refused = 0
    problems: list[str] = []
    with ros_harness() as h:
        params = {"use_stamped_cmd_vel": True, "command_rate": 0.0, "cmd_timeout": 60.0}
        h.add(
            MecanumDriveNode(
                context=h.context,
                parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
                # Private topic names: another test run that happens to share the ROS domain
                # cannot mix its commands or wheel messages into these counts.
                cli_args=[
                    "--ros-args",
                    "-r",
                    f"/cmd_vel:={CMD}",
                    "-r",
                    f"/wheel_commands:={WHEELS}",
                ],
            )
        )
        probe = DriveProbe(h)
        assert h.spin_until(lambda: probe.pub.get_subscription_count() > 0)
        assert h.spin_until(lambda: probe.node.count_publishers(WHEELS) > 0)
        # The drive's start-up probe: one zero command, before it takes /cmd_vel at all.
        assert h.spin_until(lambda: bool(probe.answers))
        assert list(probe.answers.values()) == [[0.0, 0.0, 0.0, 0.0]]
        probe.answers.clear()

        @settings(
            max_examples=BATCHES,
            deadline=None,
            derandomize=True,
            suppress_health_check=[HealthCheck.too_slow],
            database=None,
        )
        @given(st.lists(twist3, min_size=BATCH - 1, max_size=BATCH - 1))
        def one_batch(batch: list[tuple[float, float, float]]) -> None:
            nonlocal tried, refused
            sent = [(probe.send(values), values) for values in batch]
            # A valid sentinel last: the topic is reliable and ordered, so once its answer is in,
            # every command before it has been handled.
            sentinel = probe.send((0.05, 0.0, 0.1))
            got = h.spin_until(lambda: sentinel in probe.answers, timeout_s=10.0)
            assert got, "the drive did not answer a valid command within 10 s"
            for seq, values in [*sent, (sentinel, (0.05, 0.0, 0.1))]:
                tried += 1
                answer = probe.answers.pop(seq, None)
                if expected_refused(values):
                    refused += 1
                    if answer is not None:
                        problems.append(f"{values} was not refused: {answer}")
                elif answer is None:
                    problems.append(f"{values} got no wheel command")
                elif (why := within_limits(answer)) is not None:
                    problems.append(f"{values}: {why}")
            if probe.answers:
                problems.append(f"unexpected wheel commands: {probe.answers}")
                probe.answers.clear()

        one_batch()
    report("cmd_vel messages tried / refused", f"{tried} / {refused}")
    report("cmd_vel wheel commands out of limits", f"{len(problems)}")
    assert not problems, "\n".join(problems[:20])
    assert refused > tried // 10, "the generator hardly produced bad values"


# ---------------------------------------------------------------------------------------------
# Malformed serial traffic into virtual_opencr

DEVICE_ID = 200
BAD_FRAME_COUNT_ADDR = 160


class RawLink:
    """The board's pty, written to and read from byte for byte."""

    def __init__(self, path: str) -> None:
        self.port = serial.Serial(path, 1_000_000, timeout=0.05)
        self.parser = protocol.StreamParser()

    def drain(self) -> None:
        time.sleep(0.06)  # longer than the firmware's 50 ms frame time-out
        while self.port.read(4096):
            pass
        self.parser.reset()

    def request(self, frame: bytes, *, timeout_s: float = 1.0) -> protocol.Status:
        self.port.write(frame)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for packet in self.parser.feed(self.port.read(256)):
                if packet.is_status and packet.device_id == DEVICE_ID:
                    return protocol.status_from_packet(packet)
        msg = f"no status from device {DEVICE_ID} within {timeout_s} s"
        raise TimeoutError(msg)

    def answered(self, frame: bytes, *, tries: int = 3) -> protocol.Status:
        """The answer to a request; a loaded machine may miss a time-out, so retry a little."""
        for attempt in range(tries):
            try:
                return self.request(frame)
            except TimeoutError:
                if attempt == tries - 1:
                    raise
                self.drain()
        raise AssertionError  # unreachable

    def bad_frames(self) -> int:
        status = self.answered(protocol.read_packet(DEVICE_ID, BAD_FRAME_COUNT_ADDR, 4))
        return int(struct.unpack("<I", status.data)[0])

    def close(self) -> None:
        self.port.close()


def malformed_frames(rng: random.Random) -> list[tuple[str, bytes]]:
    """Frames a parser must reject, each counted once: (kind, bytes)."""
    frames: list[tuple[str, bytes]] = []
    for _ in range(30):
        good = protocol.read_packet(DEVICE_ID, rng.randrange(0, 160), rng.randrange(1, 16))
        frames.append(("bad crc", good[:-2] + bytes([good[-2] ^ 0x5A, good[-1] ^ 0x01])))
    for _ in range(10):
        length = rng.choice([0, 1, 2, 0xFFFF, 0x8000])
        frames.append(
            ("bad length", protocol.HEADER + bytes([DEVICE_ID]) + struct.pack("<H", length))
        )
    for _ in range(10):
        good = protocol.write_packet(DEVICE_ID, 16, bytes(rng.randrange(256) for _ in range(20)))
        frames.append(("truncated", good[: rng.randrange(7, len(good) - 1)]))
    return frames


def test_virtual_opencr_counts_every_malformed_frame_and_survives_random_bytes() -> None:
    board = VirtualOpenCR()
    link = RawLink(board.path)
    rng = random.Random(7)
    try:
        ping = protocol.ping_packet(DEVICE_ID)
        assert link.answered(ping).error_code == 0
        before = link.bad_frames()
        frames = malformed_frames(rng)
        for _, frame in frames:
            link.port.write(frame)
            link.drain()  # one frame at a time: a truncated one is given up after 50 ms
        counted = link.bad_frames() - before
        kinds = sorted({kind for kind, _ in frames})
        report("malformed serial frames counted", f"{counted}/{len(frames)} ({', '.join(kinds)})")
        assert counted == len(frames)

        garbage_bytes = 0
        pings = 0
        last = link.bad_frames()
        for burst in range(40):
            noise = bytes(rng.randrange(256) for _ in range(rng.randrange(64, 2048)))
            if burst % 2:  # headers in the noise make the parser start (and drop) frames
                noise = noise.replace(b"\x00", protocol.HEADER)
            link.port.write(noise)
            garbage_bytes += len(noise)
            link.drain()
            status = link.answered(ping)
            assert status.error_code == 0 and len(status.data) == 3
            pings += 1
            now = link.bad_frames()
            assert now >= last
            last = now
            assert board.process.poll() is None, "virtual_opencr died"
        report(
            "serial garbage survived",
            f"{garbage_bytes} random bytes in 40 bursts, {pings}/{pings} pings answered after, "
            f"{last - before - counted} more frames counted bad",
        )
    finally:
        link.close()
        board.stop()


# ---------------------------------------------------------------------------------------------
# Broken files into the command-line tools


def _run_all(
    commands: dict[str, list[str]], cwd: Path
) -> dict[str, subprocess.CompletedProcess[str]]:
    """Run the commands in parallel (each starts Python, rclpy, maybe MuJoCo: seconds each)."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    procs = {
        name: subprocess.Popen(
            cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
        )
        for name, cmd in commands.items()
    }
    done: dict[str, subprocess.CompletedProcess[str]] = {}
    for name, proc in procs.items():
        try:
            out, err = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
            err += "\n(timed out after 120 s)"
        done[name] = subprocess.CompletedProcess(commands[name], proc.returncode, out, err)
    return done


def _error_line(done: subprocess.CompletedProcess[str]) -> str | None:
    """The one ``error:`` line of a clean refusal, else None."""
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    # ROS nodes may log [INFO]/[WARN] lines before the refusal; the refusal is the last line.
    errors = [line for line in lines if line.startswith("error:")]
    clean = done.returncode == 1 and "Traceback" not in done.stderr and len(errors) == 1
    return errors[0] if clean and lines[-1] == errors[0] else None


def _good_bag(path: Path) -> Path:
    msgs: list[tuple[str, str, int, Any]] = []
    for i in range(500):
        t_ns = 1_000_000_000 + i * 20_000_000
        x, y = math.cos(i * 0.01), math.sin(i * 0.01)
        msgs.append(
            ("/trajectory/reference", "nav_msgs/msg/Odometry", t_ns, odom_msg(t_ns, x, y, 0.0))
        )
        msgs.append(
            ("/ground_truth/odom", "nav_msgs/msg/Odometry", t_ns, odom_msg(t_ns, x + 0.01, y, 0.0))
        )
    return write_bag(path, msgs)


def _bad_bags(tmp: Path) -> dict[str, Path]:
    bags: dict[str, Path] = {}
    rng = random.Random(3)
    for fraction in (0.1, 0.5, 0.9):
        bag = _good_bag(tmp / f"truncated_{int(fraction * 100)}")
        mcap = next(bag.glob("*.mcap"))
        mcap.write_bytes(mcap.read_bytes()[: int(mcap.stat().st_size * fraction)])
        bags[f"bag truncated to {int(fraction * 100)} %"] = bag
    bag = _good_bag(tmp / "flipped")
    mcap = next(bag.glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    for _ in range(200):
        data[rng.randrange(len(data) // 4, len(data))] = rng.randrange(256)
    mcap.write_bytes(bytes(data))
    bags["bag with 200 random bytes overwritten"] = bag
    bag = _good_bag(tmp / "noise_mcap")
    mcap = next(bag.glob("*.mcap"))
    mcap.write_bytes(bytes(rng.randrange(256) for _ in range(4096)))
    bags["bag whose mcap is random bytes"] = bag
    bag = _good_bag(tmp / "bad_metadata")
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n", encoding="utf-8")
    bags["bag with broken metadata.yaml"] = bag
    bag = tmp / "empty_dir"
    bag.mkdir()
    bags["empty directory as bag"] = bag
    return bags


WAYPOINT_FILES = {
    "waypoints without a y column": ("no_y.csv", "x,yaw\n0,0\n1,0\n1,1\n"),
    "waypoints with a word for a number": ("word.csv", "x,y\n0,0\n1,one\n2,2\n"),
    "waypoints with a short row": ("short.csv", "x,y,yaw\n0,0,0\n1\n2,2,0\n"),
    "waypoints with NaN": ("nan.csv", "x,y\n0,0\nnan,1\n2,2\n"),
    "waypoints, header only": ("header.csv", "x,y\n"),
    "waypoints, YAML not a list": ("scalar.yaml", "waypoints: 3\n"),
    "waypoints, binary garbage": ("binary.csv", None),
}


def _waypoint_file(tmp: Path, name: str, text: str | None) -> Path:
    path = tmp / name
    if text is None:
        path.write_bytes(bytes(random.Random(5).randrange(256) for _ in range(512)))
    else:
        path.write_text(text, encoding="utf-8")
    return path


def _robot_yaml_missing(tmp: Path, section: str, key: str) -> Path:
    data = yaml.safe_load(DEFAULT_ROBOT_CONFIG.read_text(encoding="utf-8"))
    del data[section][key]
    path = tmp / f"robot_without_{section}_{key}.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def test_bag_without_metadata_is_analysed_with_one_warning_line(tmp_path: Path) -> None:
    """A bag whose recorder never closed it (no metadata.yaml) is read from its storage file."""
    bag = _good_bag(tmp_path / "no_metadata")
    (bag / "metadata.yaml").unlink()
    done = subprocess.run(
        [str(BIN / "mecanum-analyze"), str(bag), "-o", str(tmp_path / "out"), "--no-figures"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"warning: {bag}: the bag was not closed")
    assert "mecanum_record --reindex" in lines[0]
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["samples"] == 500


def test_broken_files_give_one_error_line_and_exit_1(tmp_path: Path) -> None:
    commands: dict[str, list[str]] = {}
    named: dict[str, str] = {}  # what the error line must mention
    for what, bag in _bad_bags(tmp_path).items():
        commands[f"mecanum-analyze: {what}"] = [
            str(BIN / "mecanum-analyze"),
            str(bag),
            "-o",
            str(tmp_path / "out" / bag.name),
            "--no-figures",
        ]
        named[f"mecanum-analyze: {what}"] = str(bag)
    for what, (name, text) in WAYPOINT_FILES.items():
        path = _waypoint_file(tmp_path, name, text)
        commands[f"mecanum-bringup sim: {what}"] = [
            str(BIN / "mecanum-bringup"),
            "sim",
            "--trajectory",
            str(path),
            "--out",
            str(tmp_path / f"run_{name}"),
        ]
        named[f"mecanum-bringup sim: {what}"] = name
    tracker_file = _waypoint_file(tmp_path, "tracker_word.csv", "x,y\n0,zero\n1,1\n")
    commands["trajectory_tracker: waypoints with a word"] = [
        str(BIN / "trajectory_tracker"),
        "--ros-args",
        "-p",
        f"trajectory:={tracker_file}",
    ]
    named["trajectory_tracker: waypoints with a word"] = tracker_file.name
    no_radius = _robot_yaml_missing(tmp_path, "wheel", "radius_m")
    no_mass = _robot_yaml_missing(tmp_path, "chassis", "mass_kg")
    commands["mecanum-bringup sim: robot YAML without wheel.radius_m"] = [
        str(BIN / "mecanum-bringup"),
        "sim",
        "--config",
        str(no_radius),
        "--out",
        str(tmp_path / "run_cfg"),
    ]
    named["mecanum-bringup sim: robot YAML without wheel.radius_m"] = "wheel.radius_m"
    commands["mecanum_sim: robot YAML without chassis.mass_kg"] = [
        str(BIN / "mecanum_sim"),
        "--ros-args",
        "-p",
        f"config_file:={no_mass}",
    ]
    named["mecanum_sim: robot YAML without chassis.mass_kg"] = "chassis.mass_kg"
    results = _run_all(commands, tmp_path)  # fmt: skip
    failures = []
    for name, done in results.items():
        line = _error_line(done)
        if line is None or named[name] not in line:
            failures.append(f"{name}: exit {done.returncode}, stderr:\n{done.stderr[-1500:]}")
    report("broken files refused with one line", f"{len(results) - len(failures)}/{len(results)}")
    assert not failures, "\n\n".join(failures)
