"""Two hosts on one machine: network namespaces joined by a veth pair, and link faults on it.

A "robot" and a "pc" namespace each get one end of a veth pair with an address on a private /24
that exists only between the two namespaces. Nodes run in them as real processes
(``ip netns exec``), so every DDS message between the hosts crosses the veth. Link faults are
iptables rules inside the namespaces (this kernel has no ``sch_netem``): random loss with
``-m statistic``, an outage as DROP-all. Deleting a namespace deletes its rules and its end of
the link; :meth:`TwoHosts.close` does that even when a test failed.

Also a script: ``python helpers/netns.py probe SECONDS`` prints, as one JSON line, the topics the
graph of its ``ROS_DOMAIN_ID`` shows after SECONDS (used to check that domains stay apart);
``wait-odom SECONDS`` exits 0 once the drive publishes wheel odometry from the sim's states;
``publish TOPIC RATE SECONDS`` publishes numbered messages (see :func:`publish_sequence`).

Run as root (CI is). Every wait here is bounded.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

BIN = Path(sys.executable).parent  # the venv's console scripts

#: DDS settings for nodes on two hosts. UDPv4 only: Fast DDS's default shared-memory transport
#: would carry the data between processes of one machine past the veth (and past its faults).
#: SUBNET is rclpy's default discovery range; conftest.py narrows it to LOCALHOST for one-host
#: tests, so it is set back here. Multicast discovery needs ``multicast on`` and a route for
#: 224.0.0.0/4 on the veth (done by :func:`two_hosts`).
DDS_ENV: dict[str, str] = {
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
    "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",
    "PYTHONUNBUFFERED": "1",
}

RELIABILITY_PREFIX = "RELIABILITY: "
HELPER = Path(__file__).resolve()


def report(name: str, figure: str) -> str:
    """Print ``RELIABILITY: <name>: <figure>`` and append it to ``$MECANUM_RELIABILITY_LOG``.

    ``bench/reliability.py`` collects these lines, splitting at the first ": ": ``name`` must
    not contain one.
    """
    if ": " in name:
        msg = f"a figure's name must not contain ': ': {name!r}"
        raise ValueError(msg)
    line = f"{RELIABILITY_PREFIX}{name}: {figure}"
    print(line, flush=True)
    log = os.environ.get("MECANUM_RELIABILITY_LOG")
    if log:
        with Path(log).open("a", encoding="utf-8") as f:
            f.write(line + "\n")
    return line


def _run(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(list(args), capture_output=True, text=True, timeout=20, check=check)


def netns_available() -> str | None:
    """None when namespaces and iptables can be used here, else why not."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    for tool in ("ip", "iptables"):
        if shutil.which(tool) is None:
            return f"{tool} is not installed (apt-get install iproute2 iptables)"
    return None


@dataclass
class Host:
    """One network namespace and its end of the veth."""

    netns: str
    interface: str
    address: str
    loopback_only: bool = False

    def iptables(self, *rule: str) -> None:
        """Run ``iptables RULE`` inside this host."""
        _run("ip", "netns", "exec", self.netns, "iptables", *rule)

    def tc_clear(self) -> None:
        """Remove any queueing discipline a test added to the link."""
        _run("ip", "netns", "exec", self.netns, "tc", "qdisc", "del", "dev", self.interface,
             "root", check=False)  # fmt: skip


@dataclass
class NodeProcess:
    """A console script running in a namespace (or on the machine itself)."""

    name: str
    popen: subprocess.Popen[str]
    log_path: Path

    def log(self) -> str:
        """Everything the process wrote so far (stdout and stderr together)."""
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def wait_for_log(self, text: str, timeout_s: float) -> bool:
        """True once ``text`` appears in the output; False after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if text in self.log():
                return True
            if self.popen.poll() is not None:
                return text in self.log()
            time.sleep(0.05)
        return False

    def wait(self, timeout_s: float) -> int | None:
        """Exit status, or None if it is still running after ``timeout_s``."""
        try:
            return self.popen.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 10.0) -> int:
        """Send ``sig``, wait (bounded), kill if it did not exit; the exit status."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
            if self.wait(timeout_s) is None:
                self.popen.kill()
                self.popen.wait(timeout=10)
        return self.popen.returncode


@dataclass
class Graph:
    """Processes of one test, started in one ROS domain, stopped by :meth:`close`."""

    domain_id: int
    log_dir: Path
    extra_env: Mapping[str, str] = field(default_factory=dict)
    processes: list[NodeProcess] = field(default_factory=list)

    def start(
        self, name: str, script: str, *args: str, host: Host | None = None, **params: object
    ) -> NodeProcess:
        """Start console script ``script`` with ``args`` and ROS parameters ``params``."""
        cmd = [str(BIN / script), *args, "--ros-args"]
        for key, value in params.items():
            text = str(value).lower() if isinstance(value, bool) else str(value)
            cmd += ["-p", f"{key}:={text}"]
        return self.start_command(name, cmd, host=host)

    def start_command(self, name: str, cmd: Sequence[str], *, host: Host | None) -> NodeProcess:
        """Start any command, in ``host``'s namespace when given."""
        env = {
            **os.environ,
            **DDS_ENV,
            **self.extra_env,
            "ROS_DOMAIN_ID": str(self.domain_id),
            "ROS_LOG_DIR": str(self.log_dir / "ros_log"),
        }
        if host is None or host.loopback_only:
            env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        full = ["ip", "netns", "exec", host.netns, *cmd] if host is not None else list(cmd)
        log_path = self.log_dir / f"{name}.log"
        with log_path.open("w", encoding="utf-8") as log:
            popen = subprocess.Popen(
                full, stdout=log, stderr=subprocess.STDOUT, text=True, env=env,
                cwd=self.log_dir,
            )  # fmt: skip
        process = NodeProcess(name, popen, log_path)
        self.processes.append(process)
        return process

    def wait_robot_ready(self, host: Host | None, timeout_s: float = 30.0) -> None:
        """Block until the drive turns the sim's states into /odom (see wait_for_wheel_odometry)."""
        probe = self.start_command(
            "readiness", [sys.executable, str(HELPER), "wait-odom", str(timeout_s)], host=host
        )
        status = probe.wait(timeout_s + 15.0)
        if status != 0:
            msg = f"the robot's nodes never connected within {timeout_s:g} s: {probe.log()}"
            raise AssertionError(msg)

    def close(self) -> None:
        """Stop every process still running (SIGINT, then kill)."""
        for process in reversed(self.processes):
            process.stop()


@dataclass
class TwoHosts:
    """The "robot" and "pc" hosts joined by a veth pair."""

    robot: Host
    pc: Host

    @property
    def hosts(self) -> tuple[Host, Host]:
        return (self.robot, self.pc)

    def drop_incoming(self, probability: float | None = None) -> None:
        """Drop packets arriving on the link in both hosts: all, or each with ``probability``."""
        for host in self.hosts:
            match = []
            if probability is not None:
                match = ["-m", "statistic", "--mode", "random", "--probability", f"{probability}"]
            host.iptables("-A", "INPUT", "-i", host.interface, *match, "-j", "DROP")

    def heal(self) -> None:
        """Remove every link fault."""
        for host in self.hosts:
            host.iptables("-F", "INPUT")

    def dropped_packets(self) -> int:
        """Packets dropped by the fault rules so far (both hosts)."""
        total = 0
        for host in self.hosts:
            out = _run(
                "ip", "netns", "exec", host.netns, "iptables", "-L", "INPUT", "-v", "-n", "-x"
            )
            for line in out.stdout.splitlines():
                fields = line.split()
                if len(fields) > 2 and fields[2] == "DROP":
                    total += int(fields[0])
        return total

    def try_netem_delay(self, delay_ms: float) -> str | None:
        """Add a netem delay on both ends; None if it worked, else the kernel's refusal."""
        for host in self.hosts:
            result = _run(
                "ip", "netns", "exec", host.netns, "tc", "qdisc", "add", "dev", host.interface,
                "root", "netem", "delay", f"{delay_ms:g}ms", check=False,
            )  # fmt: skip
            if result.returncode != 0:
                return (result.stderr or result.stdout).strip()
        return None


@contextmanager
def two_hosts(tag: int, *, delay_ms: float | None = None) -> Iterator[TwoHosts]:
    """The robot and pc namespaces (names, subnet from ``tag``, 0..250), deleted after use.

    Joined by a veth pair; with ``delay_ms``, by two TUN interfaces and the user-space relay
    of ``delay_relay.py``, which delays every packet by ``delay_ms`` each way.
    """
    prefix = "d" if delay_ms is not None else ""
    subnet = 232 if delay_ms is not None else 231
    robot = Host(f"mecanum_{prefix}robot{tag}", f"{prefix}vrob{tag}", f"10.{subnet}.{tag}.1")
    pc = Host(f"mecanum_{prefix}pc{tag}", f"{prefix}vpc{tag}", f"10.{subnet}.{tag}.2")
    for host in (robot, pc):
        _run("ip", "netns", "del", host.netns, check=False)  # left over by a killed run
    relay: subprocess.Popen[str] | None = None
    try:
        for host in (robot, pc):
            _run("ip", "netns", "add", host.netns)
        if delay_ms is None:
            _run("ip", "link", "add", robot.interface, "type", "veth", "peer", "name", pc.interface)
        for host in (robot, pc):
            ns = host.netns
            if delay_ms is None:
                _run("ip", "link", "set", host.interface, "netns", ns)
            else:
                _run("ip", "-n", ns, "tuntap", "add", "dev", host.interface, "mode", "tun")
            _run("ip", "-n", ns, "addr", "add", f"{host.address}/24", "dev", host.interface)
            _run("ip", "-n", ns, "link", "set", "lo", "up")
            _run("ip", "-n", ns, "link", "set", host.interface, "up", "multicast", "on")
            _run("ip", "-n", ns, "route", "add", "224.0.0.0/4", "dev", host.interface)
        if delay_ms is not None:
            relay = subprocess.Popen(
                [sys.executable, str(HELPER.parent / "delay_relay.py"), robot.netns,
                 robot.interface, pc.netns, pc.interface, f"{delay_ms:g}"],
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            )  # fmt: skip
            assert relay.stdout is not None
            line = relay.stdout.readline()  # bounded: the relay attaches or exits at once
            if "relay up" not in line:
                msg = f"the delaying relay did not start: {line}{relay.stdout.read()}"
                raise RuntimeError(msg)
        yield TwoHosts(robot, pc)
    finally:
        if relay is not None:
            relay.send_signal(signal.SIGINT)
            try:
                relay.wait(timeout=10)
            except subprocess.TimeoutExpired:
                relay.kill()
                relay.wait(timeout=10)
        for host in (robot, pc):
            _run("ip", "netns", "del", host.netns, check=False)


def bag_series(bag: Path, topic: str) -> tuple[Any, list[Any]]:
    """Receive times (the recorder's wall clock, s; a NumPy array) and messages of ``topic``."""
    import numpy as np  # noqa: PLC0415
    from rosbags.highlevel import AnyReader  # noqa: PLC0415

    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        rows = [
            (t * 1e-9, reader.deserialize(raw, c.msgtype))
            for c, t, raw in reader.messages(connections)
        ]
    return np.array([t for t, _ in rows]), [m for _, m in rows]


@contextmanager
def lone_host(tag: int) -> Iterator[Host]:
    """A namespace with loopback only: one host, out of reach of any other graph on the machine."""
    host = Host(f"mecanum_one{tag}", "lo", "127.0.0.1", loopback_only=True)
    _run("ip", "netns", "del", host.netns, check=False)
    try:
        _run("ip", "netns", "add", host.netns)
        _run("ip", "-n", host.netns, "link", "set", "lo", "up")
        yield host
    finally:
        _run("ip", "netns", "del", host.netns, check=False)


def probe_topics(seconds: float) -> list[str]:
    """Topics with a publisher or subscriber in this process's ROS domain after ``seconds``."""
    import rclpy  # noqa: PLC0415 (the script's only use of rclpy)
    from rclpy.utilities import try_shutdown  # noqa: PLC0415

    rclpy.init()
    try:
        node = rclpy.create_node("topic_probe")
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        names = sorted(name for name, _ in node.get_topic_names_and_types())
        node.destroy_node()  # type: ignore[no-untyped-call]
        return names
    finally:
        try_shutdown()


def wait_for_wheel_odometry(timeout_s: float) -> bool:
    """True once an /odom message with a sim-time stamp arrives: the sim's states reach the drive.

    Separate processes may take a DDS announcement period (3 s) to discover each other; a run
    that started before that would meet a robot that does not yet hear its drive.
    """
    import rclpy  # noqa: PLC0415
    from nav_msgs.msg import Odometry  # noqa: PLC0415
    from rclpy.utilities import try_shutdown  # noqa: PLC0415

    from mecanum_description.interfaces import ODOM  # noqa: PLC0415
    from mecanum_kinematics.ros_convert import qos_profile  # noqa: PLC0415

    rclpy.init()
    try:
        node = rclpy.create_node("readiness_probe")
        got: list[Odometry] = []
        node.create_subscription(Odometry, "/odom", got.append, qos_profile(ODOM.qos))
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            if any(m.header.stamp.sec or m.header.stamp.nanosec for m in got):
                return True
        return False
    finally:
        try_shutdown()


def publish_sequence(topic: str, rate_hz: float, seconds: float) -> int:
    """Publish Odometry messages numbered 0, 1, ... (in ``pose.position.y``) on ``topic``.

    Waits (up to 30 s) for a subscriber, publishes at ``rate_hz`` for ``seconds`` over a
    reliable keep-last-1000 publisher, then waits up to 2 s for every message to be acknowledged.

    Returns:
        How many were published.
    """
    import rclpy  # noqa: PLC0415
    from nav_msgs.msg import Odometry  # noqa: PLC0415
    from rclpy.duration import Duration  # noqa: PLC0415
    from rclpy.utilities import try_shutdown  # noqa: PLC0415

    rclpy.init()
    try:
        node = rclpy.create_node("sequence_publisher")
        pub = node.create_publisher(Odometry, topic, 1000)
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        count = 0
        start = time.monotonic()
        while time.monotonic() - start < seconds:
            msg = Odometry()
            msg.pose.pose.position.y = float(count)
            pub.publish(msg)
            count += 1
            time.sleep(max(0.0, start + count / rate_hz - time.monotonic()))
        pub.wait_for_all_acked(Duration(seconds=2.0))
        return count
    finally:
        try_shutdown()


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "publish":
        n = publish_sequence(sys.argv[2], float(sys.argv[3]), float(sys.argv[4]))
        print(f"published {n}", flush=True)
        sys.exit(0)
    if len(sys.argv) == 3 and sys.argv[1] == "probe":
        print(json.dumps(probe_topics(float(sys.argv[2]))), flush=True)
        sys.exit(0)
    if len(sys.argv) == 3 and sys.argv[1] == "wait-odom":
        ready = wait_for_wheel_odometry(float(sys.argv[2]))
        print("robot ready" if ready else "no /odom from the drive", flush=True)
        sys.exit(0 if ready else 1)
    print("usage: helpers/netns.py probe SECONDS | wait-odom SECONDS", file=sys.stderr)
    sys.exit(2)
