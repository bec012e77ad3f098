"""``mecanum-bringup check-wiring --sim``: run the wiring and roller check, print, write JSON.

Argparse and printing only; the motions are :mod:`mecanum_bringup.wiring_run`, the analysis
:mod:`mecanum_bringup.wiring_check`. The simulated robot runs in-process (no ROS graph) with the
realistic sensor profile; ``--plant PLANT.yaml`` builds it from another robot YAML (with a
``wiring:`` section: wired and assembled wrong) while the check believes ``--config``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TextIO

import numpy as np

from mecanum_bringup.wiring_check import verdict
from mecanum_bringup.wiring_run import MAX_MOTION_S, MAX_TRAVEL_M, SimRobot, run_check
from mecanum_description.robot import load_robot_config
from mecanum_kinematics.drive import JOINT_NAMES_DEFAULT


def add_check_wiring_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The ``check-wiring`` subcommand."""
    p = sub.add_parser(
        "check-wiring",
        help="find wrong servo order, reversed wheels, O rollers from encoders and IMU",
        description="Pulse every pair of servos, then drive forward and on the spot, and work "
        "out from the encoders and the IMU which wheel each servo drives, which way, the "
        f"roller arrangement and lx + ly; at most {MAX_MOTION_S:g} s of motion within "
        f"{MAX_TRAVEL_M:g} m; Ctrl-C stops. Writes DIR/wiring.json.",
    )
    p.add_argument("--sim", action="store_true", required=True, help="the simulated robot")
    p.add_argument("--plant", type=Path, help="robot YAML the simulated robot is built from")
    p.add_argument("--config", type=Path, help="the believed robot YAML (default: the thesis's)")
    p.add_argument("--seed", type=int, default=0, help="realistic robot and noise seed (0)")
    p.add_argument("-o", "--out", type=Path, default=Path(), help="output folder (.)")


def run_check_wiring(args: argparse.Namespace, out: TextIO) -> int:
    """Run the check; 0 when the robot is wired as configured, 1 when not, 130 on Ctrl-C."""
    config = load_robot_config(args.config)
    radius, lx, ly = config.wheel.radius_m, config.chassis.lx_m, config.chassis.ly_m
    plant = args.plant if args.plant is not None else args.config
    robot = SimRobot(plant, realistic=True, seed=args.seed)
    print(
        f"check-wiring: the robot will now move for up to {MAX_MOTION_S:g} s, within "
        f"{MAX_TRAVEL_M:g} m of where it stands (Ctrl-C stops it)",
        file=out,
    )
    try:
        findings = run_check(robot, radius_m=radius, lx_m=lx, ly_m=ly)
    except KeyboardInterrupt:
        robot.cycle(np.zeros(4))
        print("check-wiring: stopped by Ctrl-C; the wheels were stopped, nothing written", file=out)
        return 130
    for line in verdict(findings, JOINT_NAMES_DEFAULT):
        print(line, file=out)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "wiring.json"
    path.write_text(json.dumps(findings.to_json(), indent=2) + "\n", encoding="utf-8")
    print(f"wiring:   {path}", file=out)
    return 0 if findings.ok else 1
