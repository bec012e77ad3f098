"""Simulator speed: raw mj_step, the pure core, the node in lockstep, and a roller-count study.

Run: ``.venv/bin/python bench/sim_speed.py [--quick]``. The last line printed is a JSON object
with at least ``raw_rtf``, ``core_rtf`` and ``node_rtf`` (real-time factors: simulated seconds
per wall-clock second). Figures are measured on this machine now; nothing is hard-coded.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
import yaml

from mecanum_description.interfaces import JOINT_STATES
from mecanum_description.robot import DEFAULT_ROBOT_CONFIG
from mecanum_kinematics.ros_convert import qos_profile
from mecanum_sim import MecanumSim

TWIST = (0.15, 0.05, 0.3)  # a bit of everything: forward, strafe, turn
REPEATS = 3


def raw_rtf(sim: MecanumSim, seconds: float) -> float:
    """mj_step in a Python loop, one call per physics step."""
    sim.reset()
    sim.set_command(sim.geometry.wheel_speeds_from_twist(TWIST))
    model, data = sim.model, sim.data
    steps = round(seconds / model.opt.timestep)
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return seconds / (time.perf_counter() - start)


def core_rtf(sim: MecanumSim, seconds: float, period_s: float = 0.01) -> float:
    """MecanumSim.step per 10 ms period plus every reading the node publishes."""
    sim.reset()
    wheels = sim.geometry.wheel_speeds_from_twist(TWIST)
    periods = round(seconds / period_s)
    start = time.perf_counter()
    for _ in range(periods):
        sim.step(wheels, period_s)
        _ = (sim.pose, sim.wheel_positions, sim.wheel_velocities, sim.body_twist, sim.imu)
    return seconds / (time.perf_counter() - start)


def node_rtf(seconds: float) -> float:
    """The mecanum_sim node in lockstep with a responder answering each /joint_states."""
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy  # noqa: PLC0415 (the other parts of the bench need no ROS)
    from rclpy.context import Context  # noqa: PLC0415
    from rclpy.executors import SingleThreadedExecutor  # noqa: PLC0415
    from rclpy.node import Node  # noqa: PLC0415
    from rclpy.parameter import Parameter  # noqa: PLC0415
    from sensor_msgs.msg import JointState  # noqa: PLC0415

    from mecanum_sim.sim_node import MecanumSimNode  # noqa: PLC0415

    context = Context()
    rclpy.init(context=context)
    try:
        sim_node = MecanumSimNode(
            context=context, parameter_overrides=[Parameter("lockstep", value=True)]
        )
        responder = Node("responder", context=context)
        names = ["wheel_fl_joint", "wheel_fr_joint", "wheel_rl_joint", "wheel_rr_joint"]
        speeds = [float(w) for w in sim_node._stepper.sim.geometry.wheel_speeds_from_twist(TWIST)]
        from rclpy.event_handler import (  # noqa: PLC0415
            PublisherEventCallbacks,
            SubscriptionEventCallbacks,
        )

        pub = responder.create_publisher(
            JointState,
            "/wheel_commands",
            10,
            event_callbacks=PublisherEventCallbacks(use_default_callbacks=False),
        )
        count = {"n": 0, "t0": 0.0, "t_first": None}
        command = JointState(name=names, velocity=speeds)

        def on_state(msg: JointState) -> None:
            if count["t_first"] is None:
                count["t_first"] = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                count["t0"] = time.perf_counter()
            count["n"] += 1
            command.header.stamp = msg.header.stamp
            pub.publish(command)

        responder.create_subscription(
            JointState,
            JOINT_STATES.absolute,
            on_state,
            qos_profile(JOINT_STATES.qos),  # the contract's: best effort
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
        )
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(sim_node)
        executor.add_node(responder)
        target = round(seconds / 0.01)
        deadline = time.monotonic() + 120.0
        while count["n"] < target and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        elapsed = time.perf_counter() - count["t0"]
        simulated = (count["n"] - 1) * 0.01
        executor.shutdown()
        sim_node.destroy_node()
        responder.destroy_node()
        return simulated / elapsed if elapsed > 0 else math.nan
    finally:
        rclpy.try_shutdown(context=context)


def roller_study(counts: list[int], seconds: float) -> list[dict[str, float]]:
    """Per roller count: raw speed, strafe accuracy, rolling-radius error, height ripple."""
    base = yaml.safe_load(DEFAULT_ROBOT_CONFIG.read_text(encoding="utf-8"))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in counts:
            base["rollers"]["count"] = n
            path = Path(tmp) / f"robot_{n}.yaml"
            path.write_text(yaml.safe_dump(base), encoding="utf-8")
            sim = MecanumSim.from_config(path)
            speed = max(raw_rtf(sim, seconds / REPEATS) for _ in range(REPEATS))
            g = sim.geometry
            sim.reset()
            sim.step(g.wheel_speeds_from_twist((0.0, 0.15, 0.0)), 0.3)
            y0 = sim.pose.y
            sim.step(g.wheel_speeds_from_twist((0.0, 0.15, 0.0)), 2.0)
            strafe_error = (sim.pose.y - y0) / 0.3 - 1.0
            sim.reset()
            sim.step(np.full(4, 4.0), 0.3)
            x0, q0 = sim.pose.x, sim.wheel_positions.mean()
            heights = []
            for _ in range(200):
                sim.step(np.full(4, 4.0), 0.01)
                heights.append(sim.height_m)
            radius = (sim.pose.x - x0) / (sim.wheel_positions.mean() - q0)
            rows.append(
                {
                    "rollers": n,
                    "raw_rtf": round(speed, 1),
                    "strafe_error_pct": round(100 * strafe_error, 2),
                    "radius_error_pct": round(100 * (radius / g.wheel_radius - 1.0), 2),
                    "ripple_mm": round(1e3 * (max(heights) - min(heights)), 3),
                }
            )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="Measure the simulator's real-time factor (raw MuJoCo, pure core, node in "
        "lockstep) and run a roller-count study. Last line: JSON with raw_rtf, core_rtf, node_rtf."
    )
    parser.add_argument("--quick", action="store_true", help="short runs (a few seconds in all)")
    parser.add_argument("--no-node", action="store_true", help="skip the ROS node measurement")
    args = parser.parse_args(argv)
    seconds = 2.0 if args.quick else 10.0
    counts = [6, 10, 16] if args.quick else [6, 8, 10, 12, 16]

    sim = MecanumSim.from_config()
    print(f"default model: {sim.roller_count} rollers/wheel, step {sim.timestep_s * 1e3:g} ms")
    raw_rtf(sim, 0.5)  # warm-up: caches, lazy allocations
    # Interleaved repeats, best of each (like timeit): the machine is shared, and the slowest
    # runs measure the other processes, not the simulator.
    raws, cores = [], []
    for _ in range(REPEATS):
        raws.append(raw_rtf(sim, seconds / REPEATS))
        cores.append(core_rtf(sim, seconds / REPEATS))
    raw, core = max(raws), max(cores)
    print(f"raw mj_step: {raw:.1f}x real time")
    print(f"pure core:   {core:.1f}x real time ({core / raw:.2f} of raw)")
    node = math.nan
    if not args.no_node:
        node = node_rtf(seconds / 2.0)
        print(f"node (lockstep, with a responder): {node:.1f}x real time")
    print("roller-count study (strafe 0.15 m/s, forward 4 rad/s):")
    rows = roller_study(counts, seconds / 2.0)
    for row in rows:
        print("  " + ", ".join(f"{k} {v}" for k, v in row.items()))
    result = {
        "raw_rtf": round(raw, 2),
        "core_rtf": round(core, 2),
        "core_over_raw": round(core / raw, 3),
        "node_rtf": None if math.isnan(node) else round(node, 2),
        "rollers": sim.roller_count,
        "timestep_s": sim.timestep_s,
        "roller_study": rows,
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
