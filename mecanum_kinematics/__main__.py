"""Kinematics self-check: the wheel speeds of the basic motions, to check wheel signs on a robot.

Run ``python -m mecanum_kinematics`` (or ``mecanum-kinematics``). Put the robot on blocks, command
each motion, and compare which way each wheel turns with the table: a positive speed means the
wheel turns so that it would roll the robot forward.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import TextIO

import numpy as np

from mecanum_description import DEFAULT_ROBOT
from mecanum_description.errors import MecanumError
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.urdf import geometry_from_urdf

BASIC_MOTIONS: tuple[tuple[str, tuple[float, float, float]], ...] = (
    ("forward", (1.0, 0.0, 0.0)),
    ("backward", (-1.0, 0.0, 0.0)),
    ("strafe left", (0.0, 1.0, 0.0)),
    ("strafe right", (0.0, -1.0, 0.0)),
    ("rotate left (ccw)", (0.0, 0.0, 1.0)),
    ("diagonal forward-left", (1.0, 1.0, 0.0)),
)


def self_check_table(
    geometry: MecanumGeometry,
    *,
    speed_m_s: float,
    angular_rad_s: float,
    max_wheel_speed_rad_s: float,
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Rows of (motion, twist, wheel speeds) for the basic motions, limited like the drive node."""
    rows = []
    for name, unit in BASIC_MOTIONS:
        twist = np.array([unit[0] * speed_m_s, unit[1] * speed_m_s, unit[2] * angular_rad_s])
        limited = geometry.limit_twist(twist, max_wheel_speed=max_wheel_speed_rad_s)
        rows.append((name, limited, geometry.wheel_speeds_from_twist(limited)))
    return rows


def main(argv: Sequence[str] | None = None, out: TextIO = sys.stdout) -> int:
    """Print the self-check table."""
    parser = argparse.ArgumentParser(
        prog="mecanum-kinematics",
        description="Print the wheel speeds (rad/s, + = rolls the robot forward) of the basic "
        "Mecanum motions, to check wheel order and signs on a real robot.",
    )
    parser.add_argument(
        "--wheel-radius", type=float, default=DEFAULT_ROBOT.wheel.radius_m, help="m"
    )
    parser.add_argument(
        "--lx", type=float, default=DEFAULT_ROBOT.chassis.lx_m, help="half wheelbase, m"
    )
    parser.add_argument(
        "--ly", type=float, default=DEFAULT_ROBOT.chassis.ly_m, help="half track, m"
    )
    parser.add_argument("--urdf", help="read the geometry from this URDF/xacro instead")
    parser.add_argument("--speed", type=float, default=0.2, help="linear speed, m/s (default 0.2)")
    parser.add_argument("--angular", type=float, default=1.0, help="rotation, rad/s (default 1.0)")
    args = parser.parse_args(argv)
    try:
        geometry = (
            geometry_from_urdf(args.urdf)
            if args.urdf
            else MecanumGeometry(args.wheel_radius, args.lx, args.ly)
        )
        rows = self_check_table(
            geometry,
            speed_m_s=args.speed,
            angular_rad_s=args.angular,
            max_wheel_speed_rad_s=DEFAULT_ROBOT.servo.velocity_limit_rad_s,
        )
    except (MecanumError, ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    g = geometry
    print(
        f"wheel radius {g.wheel_radius:.4f} m, lx {g.lx:.4f} m, ly {g.ly:.4f} m, "
        f"L = {g.l_sum:.4f} m",
        file=out,
    )
    print(
        "wheel order: FL (front-left), FR (front-right), RL (rear-left), RR (rear-right)", file=out
    )
    print("rad/s, positive = the wheel turns so it would roll the robot forward\n", file=out)
    header = f"{'motion':<24}{'vx m/s':>8}{'vy m/s':>8}{'wz rad/s':>10}" + "".join(
        f"{w:>8}" for w in ("FL", "FR", "RL", "RR")
    )
    print(header, file=out)
    print("-" * len(header), file=out)
    for name, twist, wheels in rows:
        print(
            f"{name:<24}{twist[0]:>8.3f}{twist[1]:>8.3f}{twist[2]:>10.3f}"
            + "".join(f"{w:>+8.2f}" for w in wheels),
            file=out,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
