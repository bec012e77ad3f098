"""Tracking after ``identify --write`` on hidden twins: the user's path, end to end.

For each seed (a realistic robot drawn from the tolerances): run the excitation on it believing
the nominal robot, ``identify --write`` a copy of the robot YAML, then follow each thesis
trajectory (fixed heading, the chosen odometry as feedback) twice on the same plant: believing
the nominal robot, and believing the identified one (``--config identified.yaml --plant
robot.yaml``). Every step is the ``mecanum-bringup`` command a user types (subprocesses, the
real lockstep graph); the error is against the simulator's true pose (``summary.json``).

    .venv/bin/python bench/twin_tracking.py [--seeds 0,1] [--odom wheel|fused] [--keep DIR]

Target (issue 14): after ``--write`` the wheel-odometry tracking error at least halved on the
thesis's trajectories (mean and max). Prints one row per seed and trajectory and the ratios.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mecanum_description.robot import DEFAULT_ROBOT_CONFIG

TRAJECTORIES = ("lemniscate", "square", "circle")


def _cli(*args: str) -> None:
    """Run one ``mecanum-bringup`` command; its output only when it fails."""
    command = [sys.executable, "-m", "mecanum_bringup.runner_cli", *args]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        print(done.stdout + done.stderr, file=sys.stderr)
        msg = f"failed ({done.returncode}): mecanum-bringup {' '.join(args)}"
        raise SystemExit(msg)


def _errors_mm(run: Path) -> tuple[float, float]:
    summary = json.loads((run / "summary.json").read_text(encoding="utf-8"))
    return 1000.0 * summary["mean_error_m"], 1000.0 * summary["max_error_m"]


def _track(out: Path, trajectory: str, seed: int, odom: str, config: Path) -> tuple[float, float]:
    run = out / f"{trajectory}-{config.stem}"
    _cli(
        "sim",
        "--trajectory",
        trajectory,
        "--realism",
        "realistic",
        "--seed",
        str(seed),
        "--odom",
        odom,
        "--config",
        str(config),
        "--plant",
        str(DEFAULT_ROBOT_CONFIG),
        "--no-figures",
        "--out",
        str(run),
    )
    return _errors_mm(run)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0,1", help="comma-separated robot seeds (0,1)")
    parser.add_argument("--odom", choices=("wheel", "fused"), default="wheel", help="(wheel)")
    parser.add_argument("--keep", type=Path, help="keep the runs in this folder")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    root = Path(tempfile.mkdtemp()) if args.keep is None else args.keep
    start = time.perf_counter()
    print(f"odometry feedback: {args.odom}; seeds {seeds}; fixed heading; mean / max mm")
    print(f"{'seed':>4} {'trajectory':<11}{'nominal belief':>18}{'after --write':>18}  ratio")
    worst = 0.0
    try:
        for seed in seeds:
            out = root / f"seed{seed}"
            identified = out / "identified.yaml"
            out.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(DEFAULT_ROBOT_CONFIG, identified)
            print(f"  seed {seed}: excitation and identify ...", file=sys.stderr, flush=True)
            exc = out / "excitation"
            _cli("sim", "--trajectory", "excitation", "--realism", "realistic", "--seed",
                 str(seed), "--odom", "wheel", "--no-figures", "--out", str(exc))  # fmt: skip
            _cli("identify", str(exc / "bag"), "--config", str(DEFAULT_ROBOT_CONFIG),
                 "--write", str(identified), "-o", str(out / "identify"))  # fmt: skip
            for trajectory in TRAJECTORIES:
                print(f"  seed {seed}: {trajectory} ...", file=sys.stderr, flush=True)
                before = _track(out, trajectory, seed, args.odom, DEFAULT_ROBOT_CONFIG)
                after = _track(out, trajectory, seed, args.odom, identified)
                ratios = (after[0] / before[0], after[1] / before[1])
                worst = max(worst, *ratios)
                print(
                    f"{seed:>4} {trajectory:<11}{before[0]:>9.2f} /{before[1]:>6.2f}"
                    f"{after[0]:>11.2f} /{after[1]:>6.2f}  {ratios[0]:.2f} / {ratios[1]:.2f}",
                    flush=True,
                )
    finally:
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)
    verdict = "met" if worst <= 0.5 else "MISSED"
    print(
        f"worst ratio after / before: {worst:.2f} (target <= 0.5: {verdict}); "
        f"{time.perf_counter() - start:.0f} s wall"
    )
    return 0 if worst <= 0.5 else 1


if __name__ == "__main__":
    raise SystemExit(main())
