"""CPU and memory of the robot side: mecanum_hw on virtual_opencr at 100 Hz, mecanum_drive and
trajectory_tracker, each its own process, as on the Raspberry Pi.

Prints each process's CPU share of one core and its resident memory over the measuring window,
and the three together; the target is at most 25 % of one core at 100 Hz. Figures from this
machine; a Raspberry Pi 4 core is several times slower, and a loaded machine reads high.

    .venv/bin/python bench/robot_cpu.py [--seconds 20] [--rate 100]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
VIRTUAL_OPENCR = REPO / "firmware" / "build" / "virtual_opencr"
TARGET_PERCENT = 25.0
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


class _StateCounter:
    """Counts /joint_states in this process (raw messages: no deserialising)."""

    def __init__(self, env: dict[str, str]) -> None:
        os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
        import rclpy  # noqa: PLC0415 (only the bench needs ROS, and after the environment is set)
        from sensor_msgs.msg import JointState  # noqa: PLC0415

        from mecanum_description.interfaces import JOINT_STATES  # noqa: PLC0415
        from mecanum_kinematics.ros_convert import qos_profile  # noqa: PLC0415

        self._rclpy = rclpy
        rclpy.init()
        self.node = rclpy.create_node("robot_cpu_bench")
        self.count = 0
        self.node.create_subscription(
            JointState, JOINT_STATES.name, self._on_state, qos_profile(JOINT_STATES.qos), raw=True
        )

    def _on_state(self, _msg: bytes) -> None:
        self.count += 1

    def run_for(self, seconds: float) -> None:
        self.count = 0
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self._rclpy.spin_once(self.node, timeout_sec=0.05)
        self.node.destroy_node()
        self._rclpy.try_shutdown()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="measuring window, s")
    parser.add_argument("--warm-up", type=float, default=5.0, help="start-up not measured, s")
    parser.add_argument("--rate", type=float, default=100.0, help="mecanum_hw poll rate, Hz")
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
    commands = {
        "mecanum_hw": [
            str(BIN / "mecanum_hw"),
            "--ros-args",
            "-p",
            f"port:={port}",
            "-p",
            f"rate:={args.rate}",
        ],
        "mecanum_drive": [str(BIN / "mecanum_drive")],
        "trajectory_tracker": [str(BIN / "trajectory_tracker")],
    }
    procs = {
        name: subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        for name, cmd in commands.items()
    }
    try:
        time.sleep(args.warm_up)
        for name, proc in procs.items():
            if proc.poll() is not None:
                err = proc.stderr.read().decode() if proc.stderr else ""
                print(f"{name} exited {proc.returncode}:\n{err}", file=sys.stderr)
                return 1
        # /joint_states counted in the window: proof that mecanum_hw polled at the rate.
        counter = _StateCounter(env)
        start_cpu = {name: cpu_seconds(p.pid) for name, p in procs.items()}
        start = time.monotonic()
        counter.run_for(args.seconds)
        wall = time.monotonic() - start
        polls_per_s = counter.count / wall
        figures = {}
        for name, proc in procs.items():
            share = 100.0 * (cpu_seconds(proc.pid) - start_cpu[name]) / wall
            figures[name] = {
                "cpu_percent_of_one_core": round(share, 1),
                "rss_mib": round(rss_mib(proc.pid), 1),
            }
    finally:
        for proc in [*procs.values(), board]:
            proc.terminate()
        for proc in [*procs.values(), board]:
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
    total = sum(f["cpu_percent_of_one_core"] for f in figures.values())
    for name, f in figures.items():
        print(
            f"{name:20s} {f['cpu_percent_of_one_core']:5.1f} % of one core  {f['rss_mib']:6.1f} MiB"
        )
    print(f"{'/joint_states':20s} {polls_per_s:5.1f} /s in the window (mecanum_hw's polls)")
    verdict = "meets" if total <= TARGET_PERCENT else "misses"
    print(
        f"{'together':20s} {total:5.1f} % of one core ({verdict} the {TARGET_PERCENT:.0f} % target)"
    )
    print(
        json.dumps(
            {
                "rate_hz": args.rate,
                "seconds": args.seconds,
                "processes": figures,
                "total_cpu_percent": round(total, 1),
                "polls_per_s": round(polls_per_s, 1),
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
