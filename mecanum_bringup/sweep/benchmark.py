"""``mecanum-bringup benchmark``: the thesis's runs as a predefined sweep.

Both odometry sources x the thesis's three trajectories x the heading modes, with the
benchmark's other options the same for every run, run on Ray like any sweep; then the table of
ours beside the thesis's Tables II-IV.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TextIO

from mecanum_bringup.run_plan import THESIS_TRAJECTORIES, OdomSource, default_out_dir
from mecanum_bringup.sweep.cli import (
    DEFAULT_TIMEOUT_S,
    SweepSettings,
    exit_code,
    print_outcome,
    run_sweep_runs,
)
from mecanum_bringup.sweep.engine import EngineOptions
from mecanum_bringup.sweep.spec import (
    Grid,
    SweepRun,
    expand,
    sim_options,
    subcommand_parser,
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


def benchmark_command(args: argparse.Namespace, out: TextIO) -> int:
    """Run the benchmark sweep and print the comparison with the thesis."""
    from mecanum_bringup.runner import build_parser, thesis_table  # noqa: PLC0415

    sim = subcommand_parser(build_parser(), "sim")
    runs = benchmark_runs(args, sim)
    root = Path(args.out or default_out_dir("benchmark"))
    print(f"mecanum-bringup benchmark: {len(runs)} runs -> {root}", file=sys.stderr)
    settings = SweepSettings(
        out_dir=root,
        engine=EngineOptions(
            workers=args.workers,
            address=args.address,
            timeout_s=args.timeout or DEFAULT_TIMEOUT_S,
        ),
        figures=not args.no_figures,
        log_level="info" if args.verbose else "warn",
    )
    outcome = run_sweep_runs(runs, sim, settings)
    entries = [
        (
            str(row["trajectory"]),
            str(row["heading"]),
            str(row["odom"]),
            float(row["mean_error_m"]),
            float(row["max_error_m"]),
        )
        for row in outcome.rows
        if row["status"] == "ok"
    ]
    print(thesis_table(entries), file=out)
    print_outcome(outcome, out, summary=False)
    return exit_code(outcome)
