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

AXES = ("odom", "trajectory", "heading")
"""The benchmark's swept options, in the table's order (the last varies fastest)."""


def benchmark_runs(args: argparse.Namespace, sim: argparse.ArgumentParser) -> list[SweepRun]:
    """The benchmark's runs: odometry, then trajectory, then heading (the table's order).

    Every other ``sim`` option the benchmark's command line has (laps, rate, config, storage,
    ...) is passed to every run unchanged; ``--set`` items too.
    """
    options = sim_options(sim)
    headings = ("fixed", "tangent") if args.heading == "both" else (args.heading,)
    columns: list[tuple[str, tuple[str, ...]]] = [
        ("odom", tuple(s.value for s in OdomSource)),
        ("trajectory", THESIS_TRAJECTORIES),
        ("heading", headings),
    ]
    for dest, info in options.items():
        value = getattr(args, dest, None)
        if dest in (*AXES, "realism", "seed") or not info.takes_value or value is None:
            continue
        columns.append((dest, (token(value),)))
    sets = [(k.strip(), (v,)) for k, _, v in (item.partition("=") for item in args.set)]
    grids = [Grid(tuple(columns), tuple(sets))]
    if getattr(args, "realism", "ideal") == "realistic":
        # The same runs on realistic robots: seeds 0..K-1 (none: the nominal robot).
        real = [*columns, ("realism", ("realistic",))]
        if getattr(args, "seeds", 0) > 0:
            real.append(("seed", tuple(token(k) for k in range(args.seeds))))
        grids.append(Grid(tuple(real), tuple(sets)))
    return expand(grids, options)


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
