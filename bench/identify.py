"""Identification on hidden twins: N seeded robots as built, excitation, identify, compare.

For each seed the realistic plant (robot drawn from the tolerances, link latency, servo lag,
register quantisation, IMU model) runs the excitation in-process (mecanum_bringup.twin), the
recorded series are identified, and the fit is compared with the plant's true values. Wheel
radii and lx + ly are compared relative to the nominal robot identified the same way (the
effective rolling radius of a Mecanum wheel is not its nominal radius). A last run: a plant
1.5 % larger in wheel radius.

    .venv/bin/python bench/identify.py [--seeds N]

Targets (issue 14): wheel radius within 0.2 %, lx + ly within 1 %, latency within 2 ms, servo
time constant within 10 %, gyro bias within 0.01 deg/s; the 1.5 % plant 1.5 +- 0.2 % larger.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace

import numpy as np

from mecanum_bringup.twin import TwinRun, identify_twin
from mecanum_description.realism import RealismProfile, nominal_plant


def _row(run: TwinRun, nominal: TwinRun) -> dict[str, float]:
    r, p = run.result, run.plant
    radius_rel = [
        (e.value / n.value) / k - 1.0
        for e, n, k in zip(
            r.wheel_radius_m, nominal.result.wheel_radius_m, p.wheel_radius_scale, strict=True
        )
    ]
    true_l = run.nominal_lx_plus_ly_m + p.lx_offset_m + p.ly_offset_m
    l_rel = (r.lx_plus_ly_m.value / nominal.result.lx_plus_ly_m.value) / (
        true_l / run.nominal_lx_plus_ly_m
    ) - 1.0
    mean_rel = (r.mean_radius_m / nominal.result.mean_radius_m) / float(
        np.mean(p.wheel_radius_scale)
    ) - 1.0
    true_latency = run.mean_command_latency_s + run.profile.link.state_latency_s
    assert r.latency_s is not None and r.servo_time_constant_s is not None
    assert r.gyro_bias_rad_s is not None
    tau_true = float(np.mean(p.servo_time_constant_s))
    return {
        "radius_worst_pct": 100.0 * max(abs(v) for v in radius_rel),
        "radius_mean_pct": 100.0 * abs(mean_rel),
        "l_pct": 100.0 * abs(l_rel),
        "latency_ms": 1e3 * abs(r.latency_s.value - true_latency),
        "tau_pct": 100.0 * abs(r.servo_time_constant_s.value / tau_true - 1.0),
        "bias_deg_s": math.degrees(abs(r.gyro_bias_rad_s.value - run.true_gyro_bias_rad_s)),
    }


TARGETS = {
    "radius_worst_pct": 0.2,
    "radius_mean_pct": 0.2,
    "l_pct": 1.0,
    "latency_ms": 2.0,
    "tau_pct": 10.0,
    "bias_deg_s": 0.01,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="hidden twins (5)")
    args = parser.parse_args()
    start = time.monotonic()
    nominal = identify_twin(seed=None)
    rows = []
    for seed in range(args.seeds):
        run = identify_twin(seed=seed)
        row = _row(run, nominal)
        rows.append(row)
        print(f"seed {seed}: " + ", ".join(f"{k} {v:.4f}" for k, v in row.items()), flush=True)
    print(f"\n{'error':18}{'mean':>10}{'worst':>10}{'target':>10}  met")
    for key, target in TARGETS.items():
        values = [r[key] for r in rows]
        met = "yes" if max(values) <= target else "NO"
        print(f"{key:18}{np.mean(values):10.4f}{max(values):10.4f}{target:10.4f}  {met}")
    big_plant = replace(nominal_plant(RealismProfile()), wheel_radius_scale=(1.015,) * 4)
    big = identify_twin(seed=None, plant=big_plant)
    ratio = big.result.mean_radius_m / nominal.result.mean_radius_m - 1.0
    print(
        f"\nplant 1.5 % larger in wheel radius: identified {100.0 * ratio:+.3f} % "
        f"(target 1.5 +- 0.2 %): {'yes' if abs(100.0 * ratio - 1.5) <= 0.2 else 'NO'}"
    )
    print(
        f"{args.seeds + 2} excitation runs in {time.monotonic() - start:.0f} s wall "
        "(loaded machine)"
    )


if __name__ == "__main__":
    main()
