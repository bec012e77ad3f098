"""CPU and memory of the robot side: mecanum_hw on virtual_opencr at 100 Hz, mecanum_drive and
trajectory_tracker, each its own process, as on the Raspberry Pi: on each executor
(``MECANUM_EXECUTOR``: rclpy's EventsExecutor, the default, and the SingleThreadedExecutor), and
the three in one process (``mecanum-bringup hw``, which also records a bag), one after the other.

Prints each process's CPU share of one core and its resident memory over the measuring window,
and the three together; the target is at most 25 % of one core at 100 Hz. Figures from this
machine; a Raspberry Pi 4 core is several times slower, and a loaded machine reads high.

    .venv/bin/python bench/robot_cpu.py [--seconds 20] [--rate 100] [--configs events,single]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
VIRTUAL_OPENCR = REPO / "firmware" / "build" / "virtual_opencr"
TARGET_PERCENT = 25.0
CONFIGS = ("events", "single", "one-process")
Commands = dict[str, list[str]]
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process, s (from /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def rss_mib(pid: int) -> float:
    """Resident set size of a process, MiB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


class _TopicCounter:
    """Counts the robot side's messages per topic in this process (raw: no deserialising)."""

    def __init__(self, env: dict[str, str]) -> None:
        os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
        import rclpy  # noqa: PLC0415 (only the bench needs ROS, and after the environment is set)
        from geometry_msgs.msg import Twist  # noqa: PLC0415
        from nav_msgs.msg import Odometry  # noqa: PLC0415
        from sensor_msgs.msg import Imu, JointState  # noqa: PLC0415

        from mecanum_description import interfaces as api  # noqa: PLC0415
        from mecanum_kinematics.ros_convert import qos_profile  # noqa: PLC0415

        self._rclpy = rclpy
        rclpy.init()
        self.node = rclpy.create_node("robot_cpu_bench")
        topics = (
            (api.JOINT_STATES, JointState),
            (api.IMU, Imu),
            (api.ODOM, Odometry),
            (api.WHEEL_COMMANDS, JointState),
            (api.CMD_VEL, Twist),
        )
        self.counts = dict.fromkeys((t.name for t, _ in topics), 0)
        self.state_topic = api.JOINT_STATES.name  # mecanum_hw's polls
        for topic, kind in topics:
            self.node.create_subscription(
                kind,
                topic.name,
                lambda _raw, name=topic.name: self._count(name),
                qos_profile(topic.qos),
                raw=True,
            )

    def _count(self, name: str) -> None:
        self.counts[name] += 1

    def run_for(self, seconds: float) -> None:
        self.counts = dict.fromkeys(self.counts, 0)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self._rclpy.spin_once(self.node, timeout_sec=0.05)
        self.node.destroy_node()
        self._rclpy.try_shutdown()


def commands_of(config: str, port: str, args: argparse.Namespace, out: Path) -> Commands:
    """The processes of a configuration.

    ``events``/``single``: the three nodes, each its own process, on that executor;
    ``one-process``: ``mecanum-bringup hw``, the three nodes and the bag recorder in one.
    """
    if config == "one-process":
        run = [str(BIN / "mecanum-bringup"), "hw", "--port", port, "--trajectory", "circle"]
        laps = str(max(1, round((args.warm_up + args.seconds) / 8.0) + 2))  # ~8 s a lap
        return {"mecanum-bringup hw": [*run, "--laps", laps, "--out", str(out), "--no-figures"]}
    return {
        "mecanum_hw": [str(BIN / "mecanum_hw"), "--ros-args", "-p", f"port:={port}",
                       "-p", f"rate:={args.rate}"],
        "mecanum_drive": [str(BIN / "mecanum_drive")],
        "trajectory_tracker": [str(BIN / "trajectory_tracker")],
    }  # fmt: skip


def measure(config: str, port: str, args: argparse.Namespace, env: dict[str, str]) -> dict:
    """Start a configuration's processes, measure them over the window, stop them.

    Returns:
        ``{"processes": {name: {cpu_percent_of_one_core, rss_mib}}, "topic_rates_hz": ...}``.
    """
    executor = "events" if config == "one-process" else config
    env = {**env, "MECANUM_EXECUTOR": executor}
    with tempfile.TemporaryDirectory() as tmp:
        commands = commands_of(config, port, args, Path(tmp) / "run")
        procs = {
            name: subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            for name, cmd in commands.items()
        }
        try:
            time.sleep(args.warm_up)
            for name, proc in procs.items():
                if proc.poll() is not None:
                    err = proc.stderr.read().decode() if proc.stderr else ""
                    msg = f"{name} exited {proc.returncode} ({config}):\n{err}"
                    raise RuntimeError(msg)
            # Counted in the window: proof that mecanum_hw polled at the rate.
            counter = _TopicCounter(env)
            start_cpu = {name: cpu_seconds(p.pid) for name, p in procs.items()}
            start = time.monotonic()
            counter.run_for(args.seconds)
            wall = time.monotonic() - start
            figures = {}
            for name, proc in procs.items():
                share = 100.0 * (cpu_seconds(proc.pid) - start_cpu[name]) / wall
                figures[name] = {
                    "cpu_percent_of_one_core": round(share, 1),
                    "rss_mib": round(rss_mib(proc.pid), 1),
                }
        finally:
            for proc in procs.values():
                proc.send_signal(signal.SIGINT)
            for proc in procs.values():
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
    rates = {name: round(n / wall, 1) for name, n in counter.counts.items()}
    polls = rates[counter.state_topic]
    return {"processes": figures, "polls_per_s": polls, "topic_rates_hz": rates}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="measuring window, s")
    parser.add_argument("--warm-up", type=float, default=5.0, help="start-up not measured, s")
    parser.add_argument("--rate", type=float, default=100.0, help="mecanum_hw poll rate, Hz")
    parser.add_argument(
        "--configs",
        default="events,single,one-process",
        help="configurations measured one after the other: events and single (three processes "
        "on that MECANUM_EXECUTOR), one-process (mecanum-bringup hw, with its recorder)",
    )
    args = parser.parse_args()
    if not VIRTUAL_OPENCR.is_file():
        print(f"build {VIRTUAL_OPENCR} first: make firmware", file=sys.stderr)
        return 1
    env = {
        **os.environ,
        "ROS_DOMAIN_ID": str(random.randint(1, 101)),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    }
    board = subprocess.Popen(
        [str(VIRTUAL_OPENCR), "--pty"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    assert board.stdout is not None
    port = board.stdout.readline().strip()
    results = {}
    try:
        for config in [c.strip() for c in args.configs.split(",") if c.strip()]:
            if config not in CONFIGS:
                print(f"unknown configuration {config!r}: {', '.join(CONFIGS)}", file=sys.stderr)
                return 2
            print(f"measuring {config} ({args.seconds:g} s) ...", flush=True)
            results[config] = measure(config, port, args, env)
    except RuntimeError as err:
        print(err, file=sys.stderr)
        return 1
    finally:
        board.terminate()
        board.wait(timeout=5)
    for config, result in results.items():
        total = sum(f["cpu_percent_of_one_core"] for f in result["processes"].values())
        result["total_cpu_percent"] = round(total, 1)
        print(f"-- {config}")
        for name, f in result["processes"].items():
            print(
                f"{name:20s} {f['cpu_percent_of_one_core']:5.1f} % of one core  "
                f"{f['rss_mib']:6.1f} MiB"
            )
        rates = ", ".join(f"{t} {r:g}" for t, r in result["topic_rates_hz"].items())
        print(f"{'messages/s':20s} {rates}")
        verdict = "meets" if total <= TARGET_PERCENT else "misses"
        target = f"{verdict} the {TARGET_PERCENT:.0f} % target"
        print(f"{'together':20s} {total:5.1f} % of one core ({target})")
    print(json.dumps({"rate_hz": args.rate, "seconds": args.seconds, "configs": results}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
