"""``mecanum-bringup benchmark``: the thesis's runs as a predefined sweep.

Both odometry sources x the thesis's three trajectories x the heading modes, with the
benchmark's other options the same for every run, run on Ray like any sweep; then the table of
ours beside the thesis's Tables II-IV (printed by ``mecanum_bringup.runner_cli``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mecanum_bringup.run_plan import THESIS_TRAJECTORIES, OdomSource, default_out_dir
from mecanum_bringup.sweep.cli import DEFAULT_TIMEOUT_S, SweepSettings
from mecanum_bringup.sweep.engine import EngineOptions
from mecanum_bringup.sweep.spec import (
    Grid,
    SweepRun,
    expand,
    sim_options,
    token,
)


def benchmark_runs(args: argparse.Namespace, sim: argparse.ArgumentParser) -> list[SweepRun]:
    """The benchmark's runs: odometry, then trajectory, then heading (the table's order)."""
    headings = ("fixed", "tangent") if args.heading == "both" else (args.heading,)
    columns: list[tuple[str, tuple[str, ...]]] = [
        ("odom", tuple(s.value for s in OdomSource)),
        ("trajectory", THESIS_TRAJECTORIES),
        ("heading", headings),
        ("laps", (token(args.laps),)),
        ("rate", (token(args.rate),)),
        ("storage", (args.storage,)),
    ]
    if args.real_time_factor is not None:
        columns.append(("real_time_factor", (token(args.real_time_factor),)))
    if args.config is not None:
        columns.append(("config", (str(args.config),)))
    sets: list[tuple[str, tuple[str, ...]]] = []
    for item in args.set:
        key, _, value = item.partition("=")
        sets.append((key.strip(), (value,)))
    return expand([Grid(tuple(columns), tuple(sets))], sim_options(sim))


def benchmark_settings(args: argparse.Namespace) -> SweepSettings:
    """Where and how the benchmark runs (``runs/<time>-benchmark`` by default)."""
    return SweepSettings(
        out_dir=Path(args.out or default_out_dir("benchmark")),
        engine=EngineOptions(
            workers=args.workers,
            address=args.address,
            timeout_s=args.timeout or DEFAULT_TIMEOUT_S,
        ),
        figures=not args.no_figures,
        log_level="info" if args.verbose else "warn",
    )
