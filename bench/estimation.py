"""Is /odom honest and how good is it? Monte-Carlo batches of wheel-only and fused odometry.

Issue 15's figures:

- **Honesty**: the NEES of /odom against the true pose, averaged over N independent runs (one
  value per run: at its end), inside the 95 % chi-square band of 3N degrees of freedom, for the
  wheel-only and the fused odometry alike.
- **Heading**: fused heading drift at rest <= 1 deg per 10 minutes; fused heading error after the
  thesis's three trajectories <= 1/5 of the wheel-only one.
- **Tracking**: with fused feedback, mean and max tracking errors <= 1/3 of the thesis's on every
  row, beside wheel-only and true-pose feedback.

Two modes:

``python bench/estimation.py --synthetic [--runs N]`` runs the filter on the synthetic robot of
:mod:`mecanum_kinematics.synthetic` (a kinematic robot drawn from the noise model: it checks the
filter, not the noise model). ``python bench/estimation.py [--seeds K]`` runs the real lockstep
graph on K realistic seeded robots (``--realism realistic --seed N``, issue 14's profile) for the
three thesis trajectories with wheel, fused and true-pose feedback, plus a 10-minute rest; it
checks the noise model against MuJoCo. Timing figures on a shared machine are pessimistic.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mecanum_kinematics.consistency import nees_band, pose_nees
from mecanum_kinematics.frames import wrap_angle
from mecanum_kinematics.fusion import FusionFilter
from mecanum_kinematics.synthetic import G, SyntheticRun, synthetic_run
from mecanum_kinematics.wheel_odometry import WheelOdometry

THESIS_CM = {
    "lemniscate": (0.53427, 1.2019),
    "square": (2.5511, 4.5986),
    "circle": (0.57503, 1.6669),
}


def _wander(t: float) -> tuple[float, float, float]:
    if t < 5.0:
        return (0.0, 0.0, 0.0)
    return (0.15 * math.cos(0.3 * t), 0.1 * math.sin(0.2 * t), 0.5 * math.sin(0.25 * t))


def _replay(run: SyntheticRun) -> tuple[list[tuple[float, float]], FusionFilter, WheelOdometry]:
    """(NEES, |heading error|) of fused and wheel odometry at the end of a run, and both."""
    fused, wheels = FusionFilter(G), WheelOdometry(G)
    stamps, q, gyro = run.stamps_s, run.wheels_rad, run.gyro_rad_s
    for k, t in enumerate(stamps):
        inc = None if k == 0 else float(gyro[k - 1] * (t - stamps[k - 1]))
        fused.update(q[k], float(t), yaw_increment_rad=inc)
        wheels.update(q[k], float(t))
    out = []
    for est in (fused, wheels):
        e = est.pose.as_array() - run.truth[-1]
        e[2] = wrap_angle(e[2])
        out.append((float(pose_nees(e, est.pose_covariance)), abs(float(e[2]))))
    return out, fused, wheels


def synthetic(runs: int) -> int:
    start = time.perf_counter()
    nees: dict[str, list[float]] = {"fused": [], "wheels": []}
    heading: dict[str, list[float]] = {"fused": [], "wheels": []}
    for seed in range(runs):
        ends, _, _ = _replay(synthetic_run(_wander, 60.0, seed=seed))
        for name, (n, h) in zip(("fused", "wheels"), ends, strict=True):
            nees[name].append(n)
            heading[name].append(h)
    low, high = nees_band(runs)
    ok = True
    print(f"synthetic robot, {runs} seeded runs of 60 s (5 s at rest, then a drive in x, y, yaw)")
    for name in ("wheels", "fused"):
        mean = float(np.mean(nees[name]))
        inside = low <= mean <= high
        ok &= inside
        print(
            f"  {name:<7} average NEES {mean:6.2f} (band {low:.2f}..{high:.2f}: "
            f"{'inside' if inside else 'OUTSIDE'}), mean |heading error| "
            f"{math.degrees(float(np.mean(heading[name]))):.3f} deg"
        )
    ratio = float(np.mean(heading["fused"]) / np.mean(heading["wheels"]))
    ok &= ratio <= 0.2
    print(f"  fused / wheel-only heading error: {ratio:.3f} (target <= 0.2)")
    rest = synthetic_run(lambda _t: (0.0, 0.0, 0.0), 600.0, seed=runs)
    _, fused, _ = _replay(rest)
    drift = math.degrees(abs(wrap_angle(fused.pose.yaw - rest.truth[-1, 2])))
    ok &= drift <= 1.0
    print(f"  fused heading drift after 10 min at rest: {drift:.4f} deg (target <= 1)")
    print(f"{time.perf_counter() - start:.0f} s wall; {'all targets met' if ok else 'MISSED'}")
    return 0 if ok else 1


def _end_error(bag: Path) -> tuple[float, float] | None:
    """(NEES, |heading error|) of /odom against the truth at the end of a bag."""
    from mecanum_bringup import bagio  # noqa: PLC0415
    from mecanum_bringup.analysis.consistency import odometry_nees  # noqa: PLC0415

    with bagio.open_bag(bag) as reader:
        odom = bagio.decode_odometry(bagio.read_raw(reader, "/odom"))
        truth = bagio.decode_odometry(bagio.read_raw(reader, "/ground_truth/odom"))
    series = odometry_nees(odom, truth)
    if not series.nees.size:
        return None
    return float(series.nees[-1]), abs(float(series.error_xyyaw[-1, 2]))


def realistic(seeds: int) -> int:
    from mecanum_bringup.run_plan import THESIS_TRAJECTORIES, OdomSource, SimRunOptions  # noqa: PLC0415
    from mecanum_bringup.runner import run_sim  # noqa: PLC0415

    fields = {f.name for f in dataclasses.fields(SimRunOptions)}
    if not {"realism", "seed"} <= fields:
        print(
            "the realistic profile (issue 14: --realism realistic --seed N) is not on this "
            "branch yet; run with --synthetic",
            file=sys.stderr,
        )
        return 2
    start = time.perf_counter()
    ends: Ends = {"wheel": [], "fused": []}
    along: dict[str, list[float]] = {"wheel": [], "fused": []}  # summary's odom_nees_mean
    track: Track = {}
    drift: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(seeds):
            for odom in (OdomSource.GROUND_TRUTH, OdomSource.WHEEL, OdomSource.FUSED):
                for name in THESIS_TRAJECTORIES:
                    options = SimRunOptions(  # type: ignore[call-arg]
                        trajectory=name, odom=odom, realism="realistic", seed=seed
                    )
                    out = Path(tmp) / options.label
                    print(f"running {options.label} ...", file=sys.stderr, flush=True)
                    result = run_sim(options, out, show_progress=False, figures=False)
                    if result.analysis is None:
                        print(f"  {options.label}: no data", file=sys.stderr)
                        continue
                    e = result.analysis.errors
                    track.setdefault((name, odom.value), []).append((e.mean_m, e.max_m))
                    end = _end_error(result.bag) if odom is not OdomSource.GROUND_TRUTH else None
                    if end is not None:
                        ends[odom.value].append(end)
                        along[odom.value].append(float(np.mean(result.analysis.odom_nees)))
            # 10 minutes at rest (the tracker's start delay) before a short circle.
            options = SimRunOptions(  # type: ignore[call-arg]
                trajectory="circle",
                odom=OdomSource.FUSED,
                realism="realistic",
                seed=seed,
                start_delay_s=600.0,
            )
            result = run_sim(
                options, Path(tmp) / (options.label + "-rest"), show_progress=False, figures=False
            )
            drift.append(_rest_drift_deg(result.bag, 600.0))
    return _report(seeds, ends, along, track, drift, time.perf_counter() - start)


def _rest_drift_deg(bag: Path, rest_s: float) -> float:
    """|fused heading error| at the end of the rest, deg."""
    from mecanum_bringup import bagio  # noqa: PLC0415
    from mecanum_bringup.analysis.consistency import odometry_nees  # noqa: PLC0415

    with bagio.open_bag(bag) as reader:
        odom = bagio.decode_odometry(bagio.read_raw(reader, "/odom"))
        truth = bagio.decode_odometry(bagio.read_raw(reader, "/ground_truth/odom"))
    series = odometry_nees(odom, truth)
    at = np.searchsorted(series.t_s, series.t_s[0] + rest_s) - 1
    return math.degrees(abs(float(series.error_xyyaw[max(at, 0), 2])))


Ends = dict[str, list[tuple[float, float]]]
Track = dict[tuple[str, str], list[tuple[float, float]]]


def _report(
    seeds: int,
    ends: Ends,
    along: dict[str, list[float]],
    track: Track,
    drift: list[float],
    wall_s: float,
) -> int:
    ok = True
    runs = {k: len(v) for k, v in ends.items()}
    print(f"realistic seeded robots: {seeds} seeds x 3 thesis trajectories")
    for name in ("wheel", "fused"):
        values = np.array(ends[name])
        if not values.size:
            continue
        low, high = nees_band(len(values))
        mean = float(np.mean(values[:, 0]))
        inside = low <= mean <= high
        ok &= inside
        print(
            f"  {name:<6} average NEES {mean:7.2f} over {runs[name]} runs (band {low:.2f}.."
            f"{high:.2f}: {'inside' if inside else 'OUTSIDE'}), mean |heading error| "
            f"{math.degrees(float(np.mean(values[:, 1]))):.3f} deg"
        )
        # The time series too: a navigation stack weighs /odom by its covariance at every
        # moment, not only at the end of a run (not a band: the samples of a run correlate).
        print(
            f"  {'':<6} NEES along the runs (summary.json odom_nees_mean), mean over runs "
            f"{float(np.mean(along[name])):.2f}, worst run {max(along[name]):.2f} (3 = honest)"
        )
    if ends["wheel"] and ends["fused"]:
        ratio = float(
            np.mean(np.array(ends["fused"])[:, 1]) / np.mean(np.array(ends["wheel"])[:, 1])
        )
        ok &= ratio <= 0.2
        print(f"  fused / wheel-only heading error: {ratio:.3f} (target <= 0.2)")
    if drift:
        worst = max(drift)
        ok &= worst <= 1.0
        print(f"  fused heading drift after 10 min at rest: worst {worst:.3f} deg (target <= 1)")
    print(f"  {'trajectory':<11}{'feedback':<14}{'mean mm':>9}{'max mm':>9}{'thesis/3':>16}")
    for (name, odom), rows in sorted(track.items()):
        mean_mm = 1e3 * float(np.mean([r[0] for r in rows]))
        max_mm = 1e3 * float(np.max([r[1] for r in rows]))
        t_mean, t_max = (10.0 * v / 3.0 for v in THESIS_CM[name])
        met = mean_mm <= t_mean and max_mm <= t_max
        if odom == "fused":
            ok &= met
        print(
            f"  {name:<11}{odom:<14}{mean_mm:9.2f}{max_mm:9.2f}{t_mean:8.2f}/{t_max:.2f}"
            f"{'  met' if met else ('  MISSED' if odom == 'fused' else '')}"
        )
    print(f"{wall_s:.0f} s wall; {'all targets met' if ok else 'MISSED'}")
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--synthetic", action="store_true", help="the synthetic robot only")
    parser.add_argument("--runs", type=int, default=40, help="synthetic: seeded runs (40)")
    parser.add_argument("--seeds", type=int, default=5, help="realistic: seeded robots (5)")
    args = parser.parse_args(argv)
    if args.synthetic:
        return synthetic(args.runs)
    return realistic(args.seeds)


if __name__ == "__main__":
    sys.exit(main())
