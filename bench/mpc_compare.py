"""The MPC tracker beside the feedback law on the same lockstep runs (``bench/tracking.py --mpc``).

Every row runs the real lockstep graph (mecanum_sim, mecanum_drive, trajectory_tracker over DDS)
twice, once per control law, with everything else equal. Sets of rows:

* ``ideal``: the thesis's three trajectories, both headings, both odometry sources, on the ideal
  robot. Target: MPC mean and max error no worse than the feedback law's on every row.
* ``fast``: each trajectory sped up until its peak wheel speed is 95 % of the servo's limit (or
  its speed 95 % of V_max / W_max, whichever binds first), true-pose feedback. Target: MPC mean
  error at most half the feedback law's, no wheel-speed or wheel-acceleration command beyond
  the limits, no fallback.
* ``realistic``: the fast rows, fixed heading, on seeded realistic robots (``--realism
  realistic``: servo lag, link latency and jitter, register quantisation, the robot as built drawn
  from robot.yaml's tolerances), seeds 0 .. K-1 (``--seeds K``, default 3; each run is
  reproducible from its seed). Same targets, on every seed; the table gives each seed's row, and
  the summary the mean and the worst (largest MPC / feedback ratio) over the seeds. The MPC
  models what ``mecanum-bringup`` derives from the realism profile (run_plan._servo_model: 6 ms
  dead time, 11 ms lag, rate weight 0.03). Measured 2026-12-22 on a shared machine, seeds 0-2
  (MPC / feedback mean ratio): lemniscate 0.46 / 0.55 / 0.53, square 0.39 / 0.44 / 0.34, circle
  0.40 / 0.56 / 0.49: 6 of 9 within 1/2, no excess, no fallback. In the runs the fast lemniscate
  and circle peak at 5.79 rad/s: 97 % of the usable wheel speed (the runner gives the tracker the
  motor's no-load 5.97 rad/s as ``max_wheel_speed``), 91 % of the velocity limit that the printed
  share is taken of (96.9 %).
* ``horizon``: the solve time of the MPC alone (no ROS) for several horizons, on one core (one
  BLAS thread; CPU time of this thread, so other processes' load does not count, and wall time),
  and the largest horizon whose p99 fits 5 ms at a 4x slow-down (a Raspberry Pi 4 core).

Figures measured on a shared machine are pessimistic (wall-clock solve times most of all); the
CPU-time figures of the horizon study are the ones to compare with the 5 ms budget.
"""

from __future__ import annotations

import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mecanum_bringup.run_plan import THESIS_TRAJECTORIES, OdomSource, SimRunOptions
from mecanum_description import DEFAULT_ROBOT
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.params import ParamValue
from mecanum_trajectory.closed_loop import KinematicPlant
from mecanum_trajectory.mpc import MpcConfig, MpcController
from mecanum_trajectory.tracker import TrackerParams
from mecanum_trajectory.trajectories import Trajectory

FAST_SHARE = 0.95
BUDGET_S = 0.005
PI_SLOWDOWN = 4.0


@dataclass(frozen=True)
class Row:
    """One run of one control law."""

    label: str
    controller: str
    mean_m: float
    max_m: float
    p50_s: float | None
    p99_s: float | None
    fallbacks: int
    speed_excess: int
    accel_excess: int
    steps: int


def _peaks(trajectory: Trajectory, geometry: MecanumGeometry) -> tuple[float, float, float]:
    """Peak wheel speed, linear speed and yaw rate of a reference."""
    s = trajectory.path(step_s=0.005)
    wheels = geometry.wheel_speeds_from_twist(s.body_twist)
    return (
        float(np.max(np.abs(wheels))),
        float(np.max(np.hypot(s.velocity[:, 0], s.velocity[:, 1]))),
        float(np.max(np.abs(s.velocity[:, 2]))),
    )


def fast_overrides(trajectory: str, heading: str) -> dict[str, ParamValue]:
    """Tracker overrides that speed a thesis trajectory up to 95 % of its binding limit."""
    nominal = TrackerParams.from_values({"trajectory": trajectory, "heading": heading})
    geometry = nominal.controller_config().geometry
    wheel, linear, angular = _peaks(nominal.reference(), geometry)
    limits = DEFAULT_ROBOT.limits
    factor = min(
        FAST_SHARE * DEFAULT_ROBOT.servo.velocity_limit_rad_s / wheel,
        FAST_SHARE * limits.max_linear_speed_m_s / linear,
        FAST_SHARE * limits.max_angular_speed_rad_s / angular if angular > 0 else np.inf,
    )
    overrides: dict[str, ParamValue] = {
        "peak_speed": nominal.peak_speed_m_s * factor,
        # Room for the fast reference: the fitting must not slow it back down.
        "reference_wheel_margin": 0.97,
    }
    if trajectory == "square":
        overrides["turn_rate"] = nominal.turn_rate_rad_s * factor
    return overrides


def _peak_wheel_share(overrides: dict[str, ParamValue], trajectory: str, heading: str) -> float:
    params = TrackerParams.from_values({"trajectory": trajectory, "heading": heading, **overrides})
    wheel, _, _ = _peaks(params.reference(), params.controller_config().geometry)
    return wheel / DEFAULT_ROBOT.servo.velocity_limit_rad_s


def _run(options: SimRunOptions, root: Path) -> Row:
    from mecanum_bringup.runner import run_sim  # noqa: PLC0415 (loads rclpy)

    print(f"running {options.label} ...", file=sys.stderr, flush=True)
    result = run_sim(options, root / options.label, show_progress=False, figures=False)
    if result.analysis is None or result.summary_path is None:
        msg = f"{options.label}: the run gave no data (state {result.state})"
        raise RuntimeError(msg)
    import json  # noqa: PLC0415

    summary = json.loads(result.summary_path.read_text())
    e = result.analysis.errors
    return Row(
        options.label, options.controller, e.mean_m, e.max_m,
        summary["controller_solve_p50_s"], summary["controller_solve_p99_s"],
        int(summary["controller_fallbacks"]), int(summary["controller_wheel_speed_excess"]),
        int(summary["controller_wheel_accel_excess"]), int(summary["controller_steps"]),
    )  # fmt: skip


def _ms(value: float | None) -> str:
    return "-" if value is None else f"{1e3 * value:.2f}"


def _table(pairs: list[tuple[Row, Row]], *, title: str) -> str:
    head = (
        f"{'run':<46}{'fb mean':>9}{'mpc mean':>9}{'fb max':>8}{'mpc max':>8}"
        f"{'fb p99':>8}{'mpc p50':>8}{'mpc p99':>8}{'fb exc v/a':>11}{'mpc exc v/a':>12}"
        f"{'fallb':>6}"
    )
    lines = [f"{title} (errors mm, solve times ms wall clock)", head, "-" * len(head)]
    for fb, mpc in pairs:
        lines.append(
            f"{fb.label:<46}{1e3 * fb.mean_m:>9.3f}{1e3 * mpc.mean_m:>9.3f}"
            f"{1e3 * fb.max_m:>8.3f}{1e3 * mpc.max_m:>8.3f}{_ms(fb.p99_s):>8}"
            f"{_ms(mpc.p50_s):>8}{_ms(mpc.p99_s):>8}"
            f"{f'{fb.speed_excess}/{fb.accel_excess}':>11}"
            f"{f'{mpc.speed_excess}/{mpc.accel_excess}':>12}{mpc.fallbacks:>6}"
        )
    return "\n".join(lines)


def _pair(options: SimRunOptions, root: Path) -> tuple[Row, Row]:
    fb = _run(options, root)
    mpc = _run(SimRunOptions(**{**options.__dict__, "controller": "mpc"}), root)
    return fb, mpc


def ideal_rows(root: Path, *, quick: bool) -> tuple[list[tuple[Row, Row]], int]:
    """The thesis rows on the ideal robot; returns the pairs and the number of targets missed."""
    pairs = []
    missed = 0
    odoms = (OdomSource.GROUND_TRUTH,) if quick else tuple(OdomSource)
    for odom in odoms:
        for name in THESIS_TRAJECTORIES:
            for heading in ("fixed", "tangent"):
                fb, mpc = _pair(SimRunOptions(trajectory=name, heading=heading, odom=odom), root)
                pairs.append((fb, mpc))
                ok = mpc.mean_m <= fb.mean_m and mpc.max_m <= fb.max_m
                missed += not ok
                print(
                    f"  {fb.label}: mean {1e3 * fb.mean_m:.3f} / {1e3 * mpc.mean_m:.3f} mm, max "
                    f"{1e3 * fb.max_m:.3f} / {1e3 * mpc.max_m:.3f} mm (feedback / MPC): MPC no "
                    f"worse: {'met' if ok else 'MISSED'}",
                    flush=True,
                )
    return pairs, missed


def fast_rows(
    root: Path, *, quick: bool, extra: dict[str, object] | None = None
) -> tuple[list[tuple[Row, Row]], int]:
    """The 95 % rows (true-pose feedback); returns the pairs and the number of targets missed."""
    pairs = []
    missed = 0
    headings = ("fixed",) if quick else ("fixed", "tangent")
    for name in THESIS_TRAJECTORIES:
        for heading in headings:
            overrides = fast_overrides(name, heading)
            share = _peak_wheel_share(overrides, name, heading)
            options = SimRunOptions(
                trajectory=name, heading=heading, tracker_overrides=overrides, **(extra or {})
            )
            fb, mpc = _pair(options, root / "fast")  # same labels as the thesis rows
            pairs.append((fb, mpc))
            ok = (
                mpc.mean_m <= 0.5 * fb.mean_m
                and mpc.speed_excess == 0
                and mpc.accel_excess == 0
                and mpc.fallbacks == 0
            )
            missed += not ok
            print(
                f"  {fb.label} (peak wheel speed {100 * share:.1f} % of the limit): mean "
                f"{1e3 * fb.mean_m:.3f} / {1e3 * mpc.mean_m:.3f} mm, excess speed/accel "
                f"{fb.speed_excess}/{fb.accel_excess} vs {mpc.speed_excess}/{mpc.accel_excess}, "
                f"fallbacks {mpc.fallbacks}: MPC mean <= half, no excess, no fallback: "
                f"{'met' if ok else 'MISSED'}",
                flush=True,
            )
    return pairs, missed


def realistic_rows(root: Path, *, seeds: int) -> tuple[list[tuple[Row, Row]], int, str]:
    """The fast fixed-heading rows on ``seeds`` seeded realistic robots.

    Returns:
        The pairs, the number of targets missed (per seed and trajectory) and a summary table:
        per trajectory the mean over the seeds of each law's mean error and the worst ratio.
    """
    pairs: list[tuple[Row, Row]] = []
    missed = 0
    for seed in range(seeds):
        seed_pairs, m = fast_rows(
            root / f"seed{seed}", quick=True, extra={"realism": "realistic", "seed": seed}
        )
        pairs += seed_pairs
        missed += m
    lines = [
        f"realistic robots, 95 % variants, fixed heading, seeds 0-{seeds - 1}: over the seeds "
        "(mean error mm; ratio MPC / feedback, target <= 0.5)",
        f"{'trajectory':<12}{'fb mean':>9}{'mpc mean':>10}{'ratio':>7}{'worst':>7}{'fb max':>8}"
        f"{'mpc max':>9}{'mpc exc v/a':>12}{'fallb':>6}",
    ]
    for name in THESIS_TRAJECTORIES:
        rows = [(fb, mpc) for fb, mpc in pairs if fb.label.startswith(f"{name}-")]
        fb_mean = float(np.mean([fb.mean_m for fb, _ in rows]))
        mpc_mean = float(np.mean([mpc.mean_m for _, mpc in rows]))
        worst = max(mpc.mean_m / fb.mean_m for fb, mpc in rows)
        excess = f"{sum(m.speed_excess for _, m in rows)}/{sum(m.accel_excess for _, m in rows)}"
        lines.append(
            f"{name:<12}{1e3 * fb_mean:>9.3f}{1e3 * mpc_mean:>10.3f}{mpc_mean / fb_mean:>7.2f}"
            f"{worst:>7.2f}{1e3 * max(fb.max_m for fb, _ in rows):>8.3f}"
            f"{1e3 * max(m.max_m for _, m in rows):>9.3f}{excess:>12}"
            f"{sum(m.fallbacks for _, m in rows):>6}"
        )
    return pairs, missed, "\n".join(lines)


def horizon_study(horizons: tuple[int, ...] = (5, 8, 10, 15, 20, 25, 35, 50)) -> str:
    """Solve time of the MPC alone per horizon, on the fast lemniscate against an ideal robot."""
    params = TrackerParams.from_values(
        {"trajectory": "lemniscate", **fast_overrides("lemniscate", "fixed")}
    )
    trajectory = params.reference()
    geometry = params.controller_config().geometry
    lines = [
        "MPC solve time alone (fast lemniscate, ideal robot, 50 Hz, one BLAS thread), ms",
        f"{'horizon':>8}{'s':>6}{'cpu p50':>9}{'cpu p99':>9}{'wall p50':>9}{'wall p99':>9}"
        f"{'4x cpu p99':>11}  fits {BUDGET_S * 1e3:g} ms at {PI_SLOWDOWN:g}x",
    ]
    best = None
    for n in horizons:
        config = MpcConfig(geometry=geometry, horizon_steps=n)
        mpc = MpcController(trajectory, config)
        plant = KinematicPlant(geometry)
        plant.reset(trajectory.start_pose())
        cpu, wall = [], []
        steps = int(trajectory.duration_s / config.period_s)
        for k in range(steps):
            c0, w0 = time.thread_time(), time.perf_counter()
            step = mpc.solve(k * config.period_s, plant.pose)
            cpu.append(time.thread_time() - c0)
            wall.append(time.perf_counter() - w0)
            mpc.record(step.twist)
            plant.step(geometry.wheel_speeds_from_twist(step.twist), config.period_s)
        cpu_p99 = float(np.percentile(cpu, 99))
        fits = PI_SLOWDOWN * cpu_p99 < BUDGET_S
        verdict = "yes" if fits else "no"
        best = n if fits else best
        lines.append(
            f"{n:>8}{n * config.period_s:>6.2f}{1e3 * np.percentile(cpu, 50):>9.2f}"
            f"{1e3 * cpu_p99:>9.2f}{1e3 * np.percentile(wall, 50):>9.2f}"
            f"{1e3 * np.percentile(wall, 99):>9.2f}{4e3 * cpu_p99:>11.2f}  {verdict}"
        )
    lines.append(f"largest horizon within {BUDGET_S * 1e3:g} ms at {PI_SLOWDOWN:g}x: {best} steps")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    """``--mpc [--quick] [--only ideal,fast,realistic,horizon] [--seeds K]``."""
    quick = "--quick" in argv
    only = {"ideal", "fast", "realistic", "horizon"}
    if "--only" in argv:
        only = set(argv[argv.index("--only") + 1].split(","))
    seeds = int(argv[argv.index("--seeds") + 1]) if "--seeds" in argv else 3
    if seeds < 1:
        print("--seeds must be at least 1", file=sys.stderr)
        return 2
    missed = 0
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        if "ideal" in only:
            pairs, m = ideal_rows(root, quick=quick)
            missed += m
            print(_table(pairs, title="ideal robot, thesis trajectories"), flush=True)
        if "fast" in only:
            pairs, m = fast_rows(root, quick=quick)
            missed += m
            print(_table(pairs, title="ideal robot, 95 % variants"), flush=True)
        if "realistic" in only:
            pairs, m, summary = realistic_rows(root, seeds=seeds)
            missed += m
            print(_table(pairs, title="realistic robots, 95 % variants, fixed heading"))
            print(summary, flush=True)
    if "horizon" in only:
        print(horizon_study(), flush=True)
    print(f"{missed} MPC target(s) missed; {time.perf_counter() - started:.0f} s wall")
    return 0 if missed == 0 else 1
