"""Bag analysis speed: ``mecanum-analyze`` against ``evo_ape bag2`` on the same generated bag.

Generates a rosbag2 (MCAP) bag of a robot circling for ``--minutes`` at ``--rate-hz``: the desired
pose on ``/trajectory/reference`` and a noisy actual pose on ``/ground_truth/odom`` with exactly
the same header stamps (so evo's nearest-stamp association and our interpolation compare the same
pairs), plus a 1 Hz ``/trajectory/status``. The messages are serialized once by rosbags and the
numbers patched into copies (:func:`mecanum_bringup.bagio.encode_odometry`), and written with the
recorder's writer (:class:`mecanum_bringup.recorder.BagSink`), whose cost per message is printed.

Then, in one run, it times:

* decoding both odometry topics into arrays: evo's ``read_bag_trajectory`` (rosbags
  deserializer, one object per message) against :mod:`mecanum_bringup.bagio` (vectorised);
* the whole command line: ``evo_ape bag2 BAG /trajectory/reference /ground_truth/odom``
  against ``mecanum-analyze BAG --no-figures`` (which also computes cross-track errors and writes
  the summary, the aligned CSV and two TUM files);

checks that evo's APE (translation) mean, max and RMSE equal ours, and prints the times and
ratios. The last line is a JSON object with every figure.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

from mecanum_bringup import bagio
from mecanum_bringup.analyze import analyze_bag
from mecanum_bringup.recorder import BagSink, Storage

RADIUS_M = 1.0
LAP_S = 20.0
NOISE_M = 0.005


def generate_bag(path: Path, *, minutes: float, rate_hz: float, seed: int = 1) -> tuple[int, float]:
    """Write the benchmark bag.

    Returns:
        Odometry messages per topic, and the recorder writer's cost per message, s.
    """
    n = round(minutes * 60.0 * rate_hz)
    t_rel = np.arange(n) / rate_hz
    start_ns = 1_700_000_000 * 1_000_000_000
    stamp_ns = start_ns + np.round(t_rel * 1e9).astype(np.int64)
    omega = 2.0 * np.pi / LAP_S
    theta = omega * t_rel
    ref_pos = np.column_stack([RADIUS_M * np.cos(theta), RADIUS_M * np.sin(theta), np.zeros(n)])
    yaw = theta + np.pi / 2.0
    quat = np.column_stack([np.zeros(n), np.zeros(n), np.sin(yaw / 2), np.cos(yaw / 2)])
    twist_lin = np.tile([RADIUS_M * omega, 0.0, 0.0], (n, 1))
    twist_ang = np.tile([0.0, 0.0, omega], (n, 1))
    rng = np.random.default_rng(seed)
    act_pos = ref_pos + np.column_stack([rng.normal(0.0, NOISE_M, (n, 2)), np.zeros(n)])
    reference = bagio.encode_odometry(
        stamp_ns=stamp_ns,
        position=ref_pos,
        orientation_xyzw=quat,
        linear=twist_lin,
        angular=twist_ang,
        frame_id="odom",
        child_frame_id="base_link",
    )
    actual = bagio.encode_odometry(
        stamp_ns=stamp_ns,
        position=act_pos,
        orientation_xyzw=quat,
        linear=twist_lin,
        angular=twist_ang,
        frame_id="odom",
        child_frame_id="base_link",
    )
    store = bagio.typestore()
    string_type = store.types["std_msgs/msg/String"]
    per_status = max(1, int(rate_hz))
    laps = int(np.ceil(t_rel[-1] / LAP_S)) if n else 1
    statuses = []
    for i in range(0, n, per_status):
        status = {
            "state": "running",
            "t_s": float(t_rel[i]),
            "progress": float(t_rel[i] / max(t_rel[-1], 1e-9)),
            "lap": int(t_rel[i] // LAP_S) + 1,
            "laps": laps,
            "lap_duration_s": LAP_S,
            "trajectory": "circle",
            "heading": "tangent",
        }
        data = store.serialize_cdr(string_type(data=json.dumps(status)), "std_msgs/msg/String")
        statuses.append(bytes(data))
    ref_rows = [row.tobytes() for row in reference]
    act_rows = [row.tobytes() for row in actual]
    # Written through the recorder's own writer: the loop times its cost per message.
    sink = BagSink(path, storage=Storage.MCAP)
    for topic, msgtype in (
        ("/trajectory/reference", bagio.ODOMETRY_TYPE),
        ("/ground_truth/odom", bagio.ODOMETRY_TYPE),
        ("/trajectory/status", "std_msgs/msg/String"),
    ):
        sink.add_topic(topic, msgtype)
    start = time.perf_counter()
    for i in range(n):
        t = int(stamp_ns[i])
        sink.write("/trajectory/reference", t, ref_rows[i])
        sink.write("/ground_truth/odom", t, act_rows[i])
        if i % per_status == 0:
            sink.write("/trajectory/status", t, statuses[i // per_status])
    counts = sink.close()
    write_s = time.perf_counter() - start
    return n, write_s / max(1, sum(counts.values()))


def time_decode_evo(bag: Path) -> tuple[float, int]:
    """Seconds for evo to read both odometry topics into trajectories."""
    from evo.tools import file_interface  # noqa: PLC0415 (optional, slow import)
    from rosbags.rosbag2 import Reader  # noqa: PLC0415

    start = time.perf_counter()
    with Reader(bag) as reader:
        ref = file_interface.read_bag_trajectory(reader, "/trajectory/reference")
        act = file_interface.read_bag_trajectory(reader, "/ground_truth/odom")
    return time.perf_counter() - start, int(ref.num_poses + act.num_poses)


def time_decode_ours(bag: Path) -> tuple[float, int]:
    """Seconds for bagio to read both odometry topics into arrays."""
    start = time.perf_counter()
    with bagio.open_bag(bag) as reader:
        ref = bagio.decode_odometry(bagio.read_raw(reader, "/trajectory/reference"))
        act = bagio.decode_odometry(bagio.read_raw(reader, "/ground_truth/odom"))
    return time.perf_counter() - start, len(ref) + len(act)


def run_evo_cli(bag: Path, work: Path) -> tuple[float, dict[str, float]]:
    """Run ``evo_ape bag2``; returns its wall time and its APE statistics."""
    evo_ape = shutil.which("evo_ape") or str(Path(sys.executable).with_name("evo_ape"))
    results = work / "evo_results.zip"
    command = [
        evo_ape,
        "bag2",
        str(bag),
        "/trajectory/reference",
        "/ground_truth/odom",
        "--t_max_diff",
        "0.001",
        "--no_warnings",
        "--save_results",
        str(results),
    ]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False, timeout=1800)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"evo_ape failed ({done.returncode}): {done.stderr.strip()[-400:]}")
    with zipfile.ZipFile(results) as archive:
        stats = json.loads(archive.read("stats.json"))
    return elapsed, {k: float(v) for k, v in stats.items()}


def run_our_cli(bag: Path, work: Path) -> tuple[float, dict[str, float]]:
    """Run ``mecanum-analyze --no-figures``; returns its wall time and its summary."""
    out = work / "ours"
    command = [
        sys.executable,
        "-m",
        "mecanum_bringup.analyze",
        str(bag),
        "-o",
        str(out),
        "--no-figures",
    ]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False, timeout=1800)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"mecanum-analyze failed ({done.returncode}): {done.stderr.strip()[-400:]}")
    summary = json.loads((out / "summary.json").read_text())
    return elapsed, summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--minutes", type=float, default=60.0, help="length of the run (default 60)"
    )
    parser.add_argument("--rate-hz", type=float, default=100.0, help="odometry rate (default 100)")
    parser.add_argument(
        "--keep", type=Path, default=None, metavar="DIR", help="keep the bag and outputs in DIR"
    )
    args = parser.parse_args(argv)

    work = Path(tempfile.mkdtemp(prefix="analysis_speed_")) if args.keep is None else args.keep
    work.mkdir(parents=True, exist_ok=True)
    bag = work / "bench_bag"
    if bag.exists():
        shutil.rmtree(bag)
    try:
        start = time.perf_counter()
        n, write_s_per_msg = generate_bag(bag, minutes=args.minutes, rate_hz=args.rate_hz)
        gen_s = time.perf_counter() - start
        print(
            f"generated {bag}: 2 x {n} odometry messages in {gen_s:.1f} s; "
            f"recorder writer {write_s_per_msg * 1e6:.1f} us per message"
        )

        evo_decode_s, evo_count = time_decode_evo(bag)
        ours_decode_s, ours_count = time_decode_ours(bag)
        print(
            f"decode both topics: evo {evo_decode_s:.2f} s, ours {ours_decode_s:.3f} s "
            f"({evo_decode_s / ours_decode_s:.1f}x), {ours_count} messages"
        )

        start = time.perf_counter()
        result = analyze_bag(bag)
        ours_analysis_s = time.perf_counter() - start
        evo_cli_s, evo_stats = run_evo_cli(bag, work)
        ours_cli_s, summary = run_our_cli(bag, work)
        print(
            f"command line: evo_ape bag2 {evo_cli_s:.2f} s, mecanum-analyze {ours_cli_s:.2f} s "
            f"({evo_cli_s / ours_cli_s:.1f}x); analyze_bag in-process {ours_analysis_s:.2f} s"
        )

        ours = {
            "mean": summary["mean_error_m"],
            "max": summary["max_error_m"],
            "rmse": summary["rmse_m"],
        }
        agree = all(np.isclose(ours[k], evo_stats[k], rtol=1e-9, atol=1e-12) for k in ours)
        for k, value in ours.items():
            print(f"APE {k:>4}: evo {evo_stats[k]:.9f} m, ours {value:.9f} m")
        print("numbers agree" if agree else "NUMBERS DIFFER")
        figures = {
            "minutes": args.minutes,
            "rate_hz": args.rate_hz,
            "messages": ours_count,
            "evo_count": evo_count,
            "samples_aligned": len(result.t_s),
            "generate_s": round(gen_s, 3),
            "recorder_write_us_per_msg": round(write_s_per_msg * 1e6, 2),
            "evo_decode_s": round(evo_decode_s, 3),
            "ours_decode_s": round(ours_decode_s, 3),
            "decode_ratio": round(evo_decode_s / ours_decode_s, 2),
            "evo_cli_s": round(evo_cli_s, 3),
            "ours_cli_s": round(ours_cli_s, 3),
            "cli_ratio": round(evo_cli_s / ours_cli_s, 2),
            "ours_analyze_bag_s": round(ours_analysis_s, 3),
            "evo_ape": evo_stats,
            "ours": ours,
            "numbers_agree": bool(agree),
        }
        print(json.dumps(figures))
        return 0 if agree else 1
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
