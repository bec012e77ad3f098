"""Sweep scaling on Ray: runs per hour with 1 and 2 workers, on a two-node cluster, Ray's overhead.

The same sweep (N runs of the thesis's circle, r = 0.5 m, one lap, lockstep, bags kept, no
figures; the runs differ only in a 0-0.07 rad fixed-heading offset, so each costs the same)
runs three times through ``mecanum-bringup sweep``'s own function:

1. local Ray, 1 worker;
2. local Ray, 2 workers (target: at least 1.7x the runs per hour of 1 worker);
3. a two-node Ray cluster on this machine (``ray.cluster_utils.Cluster``, one CPU per node),
   joined by address as a real cluster would be: the runs must spread over both nodes.

Runs per hour count from the first submission to the last result (Ray's own start and stop,
one-time costs, are printed apart). Ray's per-run overhead is, with 1 worker (runs one after
another), (sweep wall - Ray start - Ray stop - sum of the runs' own wall times in their
workers) / N: submission, scheduling, the worker process's start, result return. Target:
under 5 % of a circle run.

Usage: python bench/sweep_speed.py [--runs N] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import sys
import tempfile
from pathlib import Path

from mecanum_bringup.runner_cli import build_parser, sim_run_options
from mecanum_bringup.sweep.cli import SweepOutcome, SweepSettings, run_sweep_runs
from mecanum_bringup.sweep.engine import EngineOptions
from mecanum_bringup.sweep.spec import Grid, SweepRun, expand, sim_options, subcommand_parser

SPEEDUP_TARGET = 1.7
OVERHEAD_TARGET = 0.05


def circle_runs(n: int) -> tuple[list[SweepRun], object]:
    sim = subcommand_parser(build_parser(), "sim")
    offsets = tuple(f"{0.01 * i:.2f}" for i in range(n))
    grid = Grid(
        options=(("trajectory", ("circle",)), ("heading", ("fixed",))),
        sets=(("trajectory_tracker.heading_yaw", offsets),),
    )
    return expand([grid], sim_options(sim)), sim


def one_sweep(
    name: str, runs: list[SweepRun], sim: object, root: Path, engine: EngineOptions
) -> SweepOutcome:
    settings = SweepSettings(out_dir=root / name, engine=engine, figures=False)
    outcome = run_sweep_runs(runs, sim, settings, options_of=sim_run_options, stream=sys.stderr)  # type: ignore[arg-type]
    if outcome.failed or len(outcome.rows) != len(runs):
        reasons = {r["failure_reason"] for r in outcome.rows if r["status"] != "ok"}
        sys.exit(f"{name}: {outcome.failed} of {len(runs)} runs failed: {reasons}")
    return outcome


def per_hour(outcome: SweepOutcome) -> float:
    return 3600.0 * len(outcome.rows) / busy_s(outcome)


def busy_s(outcome: SweepOutcome) -> float:
    """The sweep's wall time without Ray's start and stop (one-time costs, printed apart)."""
    return outcome.report.wall_s - outcome.report.ray_start_s - outcome.report.ray_stop_s


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8, help="runs per sweep (8)")
    parser.add_argument("--keep", type=Path, help="keep the sweeps' folders here")
    args = parser.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    root = args.keep or Path(tempfile.mkdtemp(prefix="sweep-speed-"))
    runs, sim = circle_runs(args.runs)
    print(f"{len(runs)} circle runs per sweep, {os.cpu_count()} CPUs here; folders in {root}")

    one = one_sweep("local-1", runs, sim, root, EngineOptions(workers=1))
    two = one_sweep("local-2", runs, sim, root, EngineOptions(workers=2))

    from ray.cluster_utils import Cluster  # noqa: PLC0415

    store = 100 * 1024 * 1024
    cluster = Cluster(
        initialize_head=True, head_node_args={"num_cpus": 1, "object_store_memory": store}
    )
    try:
        cluster.add_node(num_cpus=1, object_store_memory=store)
        cluster.wait_for_nodes()
        nodes = one_sweep("cluster-2x1", runs, sim, root, EngineOptions(address=cluster.address))
    finally:
        cluster.shutdown()

    run_s = [float(r["task_wall_s"]) for r in one.rows]
    graph_s = [float(r["wall_duration_s"]) for r in one.rows]
    mean_run_s = sum(run_s) / len(run_s)
    overhead_s = (busy_s(one) - sum(run_s)) / len(run_s)
    per_node: dict[str, int] = {}
    for r in nodes.rows:
        per_node[r["node_id"][:8]] = per_node.get(r["node_id"][:8], 0) + 1
    speedup = per_hour(two) / per_hour(one)

    print()
    print(
        f"load average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs "
        "(a loaded machine distorts the scaling figures)"
    )
    header = f"{'sweep':<14}{'workers':>8}{'runs/hour':>11}{'wall [s]':>10}"
    print(f"{header}{'Ray start [s]':>15}{'Ray stop [s]':>14}")
    for name, o in (("local", one), ("local", two), ("2-node cluster", nodes)):
        print(
            f"{name:<14}{o.report.workers:>8}{per_hour(o):>11.0f}{o.report.wall_s:>10.1f}"
            f"{o.report.ray_start_s:>15.1f}{o.report.ray_stop_s:>14.1f}"
        )
    print()
    print(
        f"one circle run in its worker: {mean_run_s:.2f} s (of which the graph's following "
        f"{sum(graph_s) / len(graph_s):.2f} s; the rest: model build, discovery, analysis)"
    )
    print(
        f"2 workers / 1 worker: {speedup:.2f}x  (target >= {SPEEDUP_TARGET}x: "
        f"{'met' if speedup >= SPEEDUP_TARGET else 'NOT met'})"
    )
    print(
        f"Ray's overhead per run (1 worker): {overhead_s:.3f} s = "
        f"{100 * overhead_s / mean_run_s:.1f} %"
        f" of a circle run  (target < {100 * OVERHEAD_TARGET:.0f} %: "
        f"{'met' if overhead_s / mean_run_s < OVERHEAD_TARGET else 'NOT met'})"
    )
    print(
        f"2-node cluster: runs per node {per_node} "
        f"({'spread over both nodes' if len(per_node) == 2 else 'NOT spread'})"
    )
    figures = {
        "runs": len(runs),
        "runs_per_hour_1_worker": round(per_hour(one)),
        "runs_per_hour_2_workers": round(per_hour(two)),
        "runs_per_hour_2_node_cluster": round(per_hour(nodes)),
        "speedup_2_over_1": round(speedup, 3),
        "ray_overhead_per_run_s": round(overhead_s, 3),
        "ray_overhead_fraction": round(overhead_s / mean_run_s, 4),
        "circle_run_s": round(mean_run_s, 3),
        "cluster_runs_per_node": list(per_node.values()),
        "load_average_1min": round(os.getloadavg()[0], 1),
    }
    print(json.dumps(figures))
    if args.keep is None:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
