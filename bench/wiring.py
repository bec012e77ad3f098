"""check-wiring on every distinct miswiring: 24 servo orders x 16 senses x 2 roller layouts.

Each case runs the check's motions on the simulated robot in-process with the realistic sensor
profile (robot drawn with seed 1 and 2 alternately; O rollers a second model), and is scored:

- X rollers: named exactly (servo_to_wheel, wheel_sign, roller_layout) with every wiring
  confidence >= 0.9; the correct robot ``ok``.
- O rollers: the layout named with confidence >= 0.9; the servo order is reported as not
  determined (confidence < 0.9, "swap the wheels, run again"), never guessed.

    .venv/bin/python bench/wiring.py [--limit N] [--seed S] [--shard K/N] [--progress]
    .venv/bin/python bench/wiring.py --scales [--seeds K]

``--shard K/N`` runs every N-th case from the K-th (0-based), so N processes share the 768;
``--progress`` prints one line per case as it finishes (flushed, so a stopped run keeps them).

Prints the detection rate per layout, the worst confidence of the correct findings, the highest
confidence of a wrong finding (must stay below 0.9) the furthest travel and the time per case.

``--scales``: correctly wired robots built with wheels or ``lx + ly`` off the configuration
(x 0.95, 0.96, 1.04, 1.05, and 1: each seeded robot also draws its own +-1 % wheels and +-2 mm
lx, ly), K seeded robots each (6): the radius and ``lx + ly`` scales found, their confidence,
and whether the verdict is right (more than 3 % off as built: a confident fault, NOT OK; else
OK), scored where the robot as built is more than 1 % from the threshold.
"""

from __future__ import annotations

import argparse
import itertools
import random
import tempfile
import time
from pathlib import Path

from mecanum_bringup.wiring_check import CONFIDENT, SCALE_TOLERANCE, WIRING_KEYS
from mecanum_bringup.wiring_run import SimRobot, run_check
from mecanum_description.robot import DEFAULT_ROBOT_CONFIG, load_robot_config
from mecanum_description.wiring import WHEELS, Wiring


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--limit", type=int, help="a seeded random sample of this many cases")
    parser.add_argument("--seed", type=int, default=0, help="sample seed (0)")
    parser.add_argument("--shard", default="0/1", help="K/N: every N-th case from the K-th")
    parser.add_argument("--progress", action="store_true", help="print one line per case")
    parser.add_argument("--scales", action="store_true", help="wheel radius and lx + ly off")
    parser.add_argument("--seeds", type=int, default=6, help="robots per scale (--scales; 6)")
    args = parser.parse_args()
    if args.scales:
        scales(args.seeds)
        return
    shard, shards = (int(v) for v in args.shard.split("/"))
    if not 0 <= shard < shards:
        parser.error(f"--shard {args.shard}: need 0 <= K < N")
    cfg = load_robot_config(None)
    cases = [
        Wiring(perm, signs, layout)  # type: ignore[arg-type]
        for layout in ("X", "O")
        for perm in itertools.permutations(WHEELS)
        for signs in itertools.product((1, -1), repeat=4)
    ]
    if args.limit is not None:
        cases = random.Random(args.seed).sample(cases, args.limit)
    cases = cases[shard::shards]
    with tempfile.TemporaryDirectory() as tmp:
        o_plant = Path(tmp) / "plant_o.yaml"
        o_plant.write_text(
            DEFAULT_ROBOT_CONFIG.read_text(encoding="utf-8") + "\nwiring:\n  roller_layout: O\n",
            encoding="utf-8",
        )
        robots = {
            "X": [SimRobot(None, realistic=True, seed=s) for s in (1, 2)],
            "O": [SimRobot(o_plant, realistic=True, seed=s) for s in (1, 2)],
        }
        stats = {"X": [0, 0], "O": [0, 0]}
        worst_right, worst_wrong_conf, longest_s, travel_m = 1.0, 0.0, 0.0, 0.0
        start = time.perf_counter()
        for k, wiring in enumerate(cases):
            robot = robots[wiring.roller_layout][k % 2]
            robot.sim.rewire(wiring)
            robot.reset()
            f = run_check(
                robot, radius_m=cfg.wheel.radius_m, lx_m=cfg.chassis.lx_m, ly_m=cfg.chassis.ly_m
            )
            layout = wiring.roller_layout
            stats[layout][1] += 1
            if layout == "X":
                right = f.wiring == wiring and f.certain and f.ok == wiring.is_nominal
                conf = min(f.confidence[key] for key in WIRING_KEYS)
            else:
                right = (
                    f.wiring.roller_layout == "O"
                    and f.confidence["roller_layout"] >= CONFIDENT
                    and f.confidence["servo_to_wheel"] < CONFIDENT
                    and not f.ok
                )
                conf = f.confidence["roller_layout"]
            if right:
                stats[layout][0] += 1
                worst_right = min(worst_right, conf)
            else:
                truth, found = wiring.to_dict(), f.wiring.to_dict()
                # Only a finding whose value is wrong counts (with O rollers the order and
                # directions are not to be claimed at all).
                wrong = [
                    key
                    for key in WIRING_KEYS
                    if f.confidence[key] >= CONFIDENT
                    and (found[key] != truth[key] or (layout == "O" and key != "roller_layout"))
                ]
                worst_wrong_conf = max(
                    worst_wrong_conf, max((f.confidence[k] for k in wrong), default=0.0)
                )
                print(f"missed: {wiring} -> {f.wiring} {f.confidence}", flush=True)
            if args.progress:
                conf_text = " ".join(f"{key}={f.confidence[key]:.3f}" for key in WIRING_KEYS)
                print(
                    f"case {k + 1}/{len(cases)} {'named' if right else 'MISSED'} "
                    f"{wiring.roller_layout} {list(wiring.servo_to_wheel)} "
                    f"{list(wiring.wheel_sign)} {conf_text}",
                    flush=True,
                )
            longest_s = max(longest_s, robot.sim.time_s)
            travel_m = max(travel_m, robot.max_travel_m)
        elapsed = time.perf_counter() - start
    for layout, (hit, n) in stats.items():
        if n:
            print(f"{layout} rollers: {hit}/{n} named ({100.0 * hit / n:.1f} %)")
    print(f"worst confidence of a correct finding: {worst_right:.3f}")
    print(f"highest confidence of a wrong finding: {worst_wrong_conf:.3f} (< 0.9: never claimed)")
    print(
        f"routine: {longest_s:.1f} s simulated per case; {elapsed / len(cases):.2f} s wall per case"
    )


def _scaled_plant(directory: Path, what: str, scale: float) -> Path:
    """The default robot YAML with the wheel radius or lx (for lx + ly) scaled."""
    cfg = load_robot_config(None)
    text = DEFAULT_ROBOT_CONFIG.read_text(encoding="utf-8")
    if what == "radius":
        old, new = f"  radius_m: {cfg.wheel.radius_m:g}\n", cfg.wheel.radius_m * scale
        key = "radius_m"
    else:  # lx + ly through lx alone
        lsum = cfg.chassis.lx_m + cfg.chassis.ly_m
        old, new = f"  lx_m: {cfg.chassis.lx_m:.2f}\n", cfg.chassis.lx_m + (scale - 1.0) * lsum
        key = "lx_m"
    if old not in text:
        msg = f"robot.yaml has no line {old!r} to scale"
        raise SystemExit(msg)
    path = directory / f"plant_{what}_{scale}.yaml"
    path.write_text(text.replace(old, f"  {key}: {new:.6f}\n", 1), encoding="utf-8")
    return path


def scales(seeds: int) -> None:
    """Radius and lx + ly off by 4-5 % (and not): found, and the verdict right."""
    cfg = load_robot_config(None)
    lsum_m = cfg.chassis.lx_m + cfg.chassis.ly_m
    right = decided = 0
    errors: dict[str, list[float]] = {"radius": [], "lx+ly": []}
    start = time.perf_counter()
    print(
        f"{'plant':<16}{'seed':>5}{'true':>8}{'found':>8}{'error %':>9}{'conf':>7}"
        f"{'other':>8}  verdict"
    )
    with tempfile.TemporaryDirectory() as tmp:
        cases = [("radius", 1.0)] + [
            (w, s) for w in ("radius", "lx+ly") for s in (0.95, 0.96, 1.04, 1.05)
        ]
        for what, scale in cases:
            plant = _scaled_plant(Path(tmp), what, scale)
            for seed in range(seeds):
                robot = SimRobot(plant, realistic=True, seed=seed)
                f = run_check(
                    robot,
                    radius_m=cfg.wheel.radius_m,
                    lx_m=cfg.chassis.lx_m,
                    ly_m=cfg.chassis.ly_m,
                )
                assert robot.chain is not None
                drawn = robot.chain.plant
                if what == "radius":  # this robot's mean wheel as built
                    truth = scale * sum(drawn.wheel_radius_scale) / 4.0
                    found, key = f.radius_scale, "radius_scale"
                    other = f.lx_plus_ly_scale
                else:
                    truth = scale + (drawn.lx_offset_m + drawn.ly_offset_m) / lsum_m
                    found, key = f.lx_plus_ly_scale, "lx_plus_ly_scale"
                    other = f.radius_scale
                if found is not None:
                    errors[what].append(100.0 * (found / truth - 1.0))
                # Within 1 % of the 3 % threshold the robot's own effective radius (rollers,
                # load) decides: not scored.
                decidable = abs(abs(truth - 1.0) - SCALE_TOLERANCE) > 0.01
                off = abs(truth - 1.0) > SCALE_TOLERANCE
                good = (
                    not f.ok and found is not None and abs(found - 1.0) > SCALE_TOLERANCE
                    if off
                    else f.ok
                )
                if decidable:
                    decided += 1
                    right += good
                mark = ("right" if good else "WRONG") if decidable else "not scored"
                print(
                    f"{what + ' x' + str(scale):<16}{seed:>5}{truth:>8.4f}"
                    f"{'-' if found is None else f'{found:.4f}':>8}"
                    f"{'-' if found is None else f'{100.0 * (found / truth - 1.0):+.2f}':>9}"
                    f"{f.confidence[key]:>7.3f}{'-' if other is None else f'{other:.4f}':>8}  "
                    f"{'OK' if f.ok else 'NOT OK'} ({mark})",
                    flush=True,
                )
    elapsed = time.perf_counter() - start
    for what, errs in errors.items():
        if errs:
            print(
                f"{what}: error found / as built mean {sum(errs) / len(errs):+.2f} %, "
                f"worst {max(errs, key=abs):+.2f} % ({len(errs)} found)"
            )
    runs = len(cases) * seeds
    print(f"verdicts right: {right}/{decided} scored; {elapsed / runs:.1f} s wall per case")


if __name__ == "__main__":
    main()
