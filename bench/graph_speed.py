"""Speed of the whole graph in lockstep, beside the raw MuJoCo speed of the same model.

Run: ``.venv/bin/python bench/graph_speed.py [--trajectory lemniscate] [--repeat 1]``. Runs
``mecanum-bringup sim --lockstep`` in-process (mecanum_sim, mecanum_drive, trajectory_tracker and
the bag recorder talking over DDS) and reports simulated time / wall time of the run (from the
first state to the end of the trajectory; start-up and analysis excluded), and, in the same run,
``mj_step`` alone on the same model. Target: the graph at least 10x real time. The last line is a
JSON object; nothing is hard-coded.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import tempfile
import time
from pathlib import Path

import mujoco

os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from mecanum_bringup.run_plan import OdomSource, SimRunOptions
from mecanum_bringup.runner import run_sim
from mecanum_sim import MecanumSim


def raw_rtf(seconds: float) -> float:
    """``mj_step`` in a loop on the default model, driving forward and turning."""
    sim = MecanumSim.from_config()
    # One core step sets the actuator inputs (the servo model has two per wheel).
    sim.step(sim.geometry.wheel_speeds_from_twist((0.15, 0.05, 0.3)), sim.timestep_s)
    steps = round(seconds / sim.model.opt.timestep)
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(sim.model, sim.data)
    return seconds / (time.perf_counter() - start)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trajectory", default="lemniscate", help="trajectory (lemniscate)")
    parser.add_argument("--odom", default="ground-truth", choices=[s.value for s in OdomSource])
    parser.add_argument("--rate", type=float, default=50.0, help="control rate, Hz (50)")
    parser.add_argument("--repeat", type=int, default=1, help="graph runs (the best is kept)")
    args = parser.parse_args()

    raw_before = raw_rtf(10.0)
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeat):
            options = SimRunOptions(
                trajectory=args.trajectory, odom=OdomSource(args.odom), rate_hz=args.rate
            )
            result = run_sim(options, Path(tmp) / f"run{k}", show_progress=False, figures=False)
            assert result.analysis is not None, "the run produced no data"
            sim_s = result.analysis.sim_duration_s
            runs.append(
                {
                    "sim_s": sim_s,
                    "wall_s": result.wall_duration_s,
                    "rtf": sim_s / result.wall_duration_s,
                    "mean_error_m": result.analysis.errors.mean_m,
                    "messages": sum(result.recorded.values()),
                }
            )
    raw_after = raw_rtf(10.0)
    best = max(runs, key=lambda r: r["rtf"])
    raw = (raw_before + raw_after) / 2
    print(f"graph in lockstep ({args.trajectory}, {args.odom}, {args.rate:g} Hz control):")
    for r in runs:
        print(
            f"  {r['sim_s']:.1f} s simulated in {r['wall_s']:.2f} s wall: {r['rtf']:.1f}x real "
            f"time, {r['messages'] / r['wall_s']:.0f} recorded messages/s"
        )
    print(
        f"raw mj_step on the same model: {raw:.1f}x real time "
        f"(before {raw_before:.1f}, after {raw_after:.1f})"
    )
    print(
        f"graph / raw: {best['rtf'] / raw:.2f}; "
        f"target graph >= 10x: {'met' if best['rtf'] >= 10 else 'NOT met'}"
    )
    print(
        json.dumps(
            {
                "graph_rtf": round(best["rtf"], 2),
                "raw_rtf": round(raw, 2),
                "graph_over_raw": round(best["rtf"] / raw, 3),
                "runs": runs,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
