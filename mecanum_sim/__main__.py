"""``python -m mecanum_sim``: drive the simulated robot with a constant twist, optionally render.

Prints where the robot ended up next to what the kinematics predict; ``--render`` writes a PNG
of the last frame, or a GIF/MP4 of the whole run with a camera that follows the robot (needs
``MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa`` on a machine without a display).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from mecanum_description.errors import MecanumError
from mecanum_kinematics.frames import wrap_angle
from mecanum_kinematics.odometry import Pose2D, arc_displacement
from mecanum_sim.core import MecanumSim


@dataclass(frozen=True)
class DemoResult:
    """Outcome of :func:`run_demo`: the simulated and the kinematically predicted end pose."""

    simulated: Pose2D
    predicted: Pose2D
    seconds: float
    output: Path | None


def run_demo(
    sim: MecanumSim,
    twist: Sequence[float],
    seconds: float,
    *,
    render_path: Path | None = None,
) -> DemoResult:
    """Drive ``twist`` (m/s, m/s, rad/s) for ``seconds`` from the origin.

    Args:
        sim: The simulation (reset here).
        twist: Body twist ``(vx, vy, wz)``.
        seconds: Duration, s.
        render_path: ``.png``: last frame; ``.gif``/``.mp4``: the run; None: no rendering.
    """
    sim.reset()
    wheels = sim.geometry.wheel_speeds_from_twist(np.asarray(twist, dtype=np.float64))
    if render_path is not None and render_path.suffix in (".gif", ".mp4"):
        from mecanum_sim.render import record_run  # noqa: PLC0415 (needs OpenGL)

        record_run(sim, lambda _t: wheels, seconds, render_path)
    else:
        sim.step(wheels, seconds)
        if render_path is not None:
            from PIL import Image  # noqa: PLC0415 (Pillow comes with matplotlib)

            from mecanum_sim.render import render_frame  # noqa: PLC0415 (needs OpenGL)

            Image.fromarray(render_frame(sim, width=960, height=640)).save(render_path)
    delta = arc_displacement(np.asarray(twist, dtype=np.float64) * seconds, 0.0)
    predicted = Pose2D(float(delta[0]), float(delta[1]), float(wrap_angle(delta[2])))
    return DemoResult(sim.pose, predicted, sim.time_s, render_path)


def main(argv: Sequence[str] | None = None, out: TextIO = sys.stdout) -> int:
    """Command line entry point."""
    parser = argparse.ArgumentParser(
        prog="python -m mecanum_sim",
        description="Drive the simulated Mecanum robot with a constant body twist and compare "
        "the end pose with the kinematics' prediction.",
    )
    parser.add_argument(
        "--twist",
        nargs=3,
        type=float,
        default=(0.15, 0.05, 0.2),
        metavar=("VX", "VY", "WZ"),
        help="body twist, m/s m/s rad/s (default 0.15 0.05 0.2)",
    )
    parser.add_argument("--seconds", type=float, default=5.0, help="duration, s (default 5)")
    parser.add_argument("--config", help="robot YAML (default: mecanum_bringup/config/robot.yaml)")
    parser.add_argument("--render", type=Path, help="write a .png frame or a .gif/.mp4 of the run")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.seconds) and 0.0 < args.seconds <= 600.0):
        parser.error(f"--seconds must be in (0, 600], got {args.seconds}")
    try:
        sim = MecanumSim.from_config(args.config)
        result = run_demo(sim, args.twist, args.seconds, render_path=args.render)
    except (MecanumError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    s, p = result.simulated, result.predicted
    print(f"{sim.roller_count} rollers/wheel, geometry {sim.geometry}", file=out)
    print(f"after {result.seconds:.2f} s of twist {tuple(args.twist)}:", file=out)
    print(f"  simulated  x {s.x:+.4f} m  y {s.y:+.4f} m  yaw {s.yaw:+.4f} rad", file=out)
    print(f"  kinematics x {p.x:+.4f} m  y {p.y:+.4f} m  yaw {p.yaw:+.4f} rad", file=out)
    if result.output is not None:
        print(f"wrote {result.output}", file=out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
