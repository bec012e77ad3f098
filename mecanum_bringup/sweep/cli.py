"""``mecanum-bringup sweep``: many ``sim`` runs at once on Ray, and their results in one table.

``mecanum-bringup sweep SPEC.yaml`` or the grid on the command line
(``--trajectory circle square --heading fixed tangent --seeds 0-7 --set servo.velocity_gain_per_
rad_s=0.5,1,2``): every ``sim`` option can take several values, the sweep runs the cartesian
product. :func:`run_sweep_runs` is the function behind the command (the benchmark and
``bench/sweep_speed.py`` call it too); it returns a :class:`SweepOutcome`.
"""

from __future__ import annotations

import argparse
import signal
import sys
import tempfile
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any, TextIO

from mecanum_bringup.overrides import apply_overrides, sim_node_tables
from mecanum_bringup.run_plan import SimRunOptions, default_out_dir
from mecanum_bringup.sweep.engine import (
    EngineOptions,
    EngineReport,
    driver_host,
    now_utc,
    run_sweep,
)
from mecanum_bringup.sweep.progress import SweepProgress
from mecanum_bringup.sweep.results import (
    CSV_NAME,
    JOURNAL_NAME,
    PARQUET_NAME,
    SUMMARY_NAME,
    SWEEP_JSON_NAME,
    GroupSummary,
    Journal,
    format_summary,
    summarize,
    table_rows,
    write_csv,
    write_parquet,
    write_sweep_json,
)
from mecanum_bringup.sweep.spec import (
    SEED_ALIAS,
    Grid,
    SweepError,
    SweepRun,
    check_argv,
    columns_of,
    expand,
    expand_values,
    grids_from_spec,
    load_spec_file,
    sim_options,
    swept_columns,
)
from mecanum_bringup.sweep.task import METRICS, RunOutcome, RunRequest

DEFAULT_TIMEOUT_S = 600.0


@dataclass(frozen=True)
class SweepSettings:
    """Where and how a sweep runs.

    Attributes:
        out_dir: The sweep's folder (``runs/`` holds a folder per run).
        engine: Workers, Ray address, time-out, retries.
        bags: Keep each run's bag.
        figures: Write each run's figures and the sweep's.
        retry_failed: Run again the runs an earlier invocation recorded as failed.
        log_level: Least severity of the nodes' log lines in each ``run.log``.
    """

    out_dir: Path
    engine: EngineOptions = field(default_factory=EngineOptions)
    bags: bool = True
    figures: bool = True
    retry_failed: bool = False
    log_level: str = "warn"


@dataclass(frozen=True)
class SweepOutcome:
    """A finished (or interrupted) sweep.

    Attributes:
        out_dir: The sweep's folder.
        rows: One table row per finished run of the sweep, in sweep order.
        swept: The parameters that vary.
        groups: The summary, grouped by the swept parameters but the seed.
        report: What the engine did.
        files: Name -> path of what was written (results.csv, sweep.json, figures, ...).
        total: Runs in the sweep.
    """

    out_dir: Path
    rows: list[dict[str, Any]]
    swept: list[str]
    groups: list[GroupSummary]
    report: EngineReport
    files: dict[str, Path]
    total: int

    @property
    def failed(self) -> int:
        """Runs recorded as failed."""
        return sum(1 for r in self.rows if r["status"] != "ok")


def split_values(text: str) -> list[str]:
    """``0.5,1,2`` -> three values; commas inside ``[...]`` belong to a list value."""
    out: list[str] = []
    depth = 0
    current = ""
    for ch in text:
        depth += ch == "["
        depth -= ch == "]"
        if ch == "," and depth == 0:
            out.append(current)
            current = ""
        else:
            current += ch
    out.append(current)
    return [v.strip() for v in out]


OptionsOf = Callable[[argparse.Namespace], SimRunOptions]
"""``sim``'s function from its parsed command line to the run (before ``--set``)."""


def check_runs(
    runs: Sequence[SweepRun], sim_parser: argparse.ArgumentParser, options_of: OptionsOf
) -> dict[str, tuple[SimRunOptions, tuple[str, ...]]]:
    """Each run's options, as ``sim`` makes them; a bad run is refused before anything starts.

    Each distinct set of ``--set`` items is applied once into a scratch folder, so a key that
    names no field or parameter, or a value out of range, fails here with its message.

    Returns:
        run_id -> (the run's options before ``--set``, its ``--set`` items).

    Raises:
        SweepError, MecanumError: The first bad run's problem.
    """
    out: dict[str, tuple[SimRunOptions, tuple[str, ...]]] = {}
    seen: set[tuple[str, ...]] = set()
    with tempfile.TemporaryDirectory(prefix="mecanum-sweep-check-") as scratch:
        for i, run in enumerate(runs):
            args = check_argv(sim_parser, run.argv)
            options = options_of(args)
            assignments = tuple(args.set)
            out[run.run_id] = (options, assignments)
            key = (str(options.config_path), *assignments)
            if key not in seen:
                seen.add(key)
                apply_overrides(
                    options, assignments, Path(scratch) / str(i), tables=sim_node_tables()
                )
    return out


def _row_of(requests: Mapping[str, RunRequest]) -> Any:
    def row_of(run: SweepRun, outcome: RunOutcome, attempts: int, reason: str) -> dict[str, Any]:
        metrics = {k: outcome.metrics.get(k) for k in METRICS}
        return {
            "run_id": run.run_id,
            "params": dict(run.params),
            **metrics,
            "status": "ok" if outcome.status == "ok" else "failed",
            "failure_reason": reason,
            "attempts": attempts,
            "task_wall_s": outcome.task_wall_s,
            "host": outcome.host,
            "node_id": outcome.node_id,
            "ros_domain": outcome.ros_domain,
            "out_dir": requests[run.run_id].out_dir,
            "finished_utc": now_utc(),
        }

    return row_of


@contextmanager
def _stop_on_signals() -> Iterator[threading.Event]:
    """An event set by Ctrl-C (SIGINT) or SIGTERM while the block runs: the sweep stops."""
    stop = threading.Event()

    def handler(_signum: int, _frame: FrameType | None) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def run_sweep_runs(
    runs: Sequence[SweepRun],
    sim_parser: argparse.ArgumentParser,
    settings: SweepSettings,
    *,
    options_of: OptionsOf,
    stream: TextIO = sys.stderr,
) -> SweepOutcome:
    """Check, run (skipping what ``settings.out_dir`` holds done) and tabulate a sweep.

    Args:
        runs: The sweep's runs.
        sim_parser: ``mecanum-bringup sim``'s parser (each run's command line goes through it).
        settings: Where and how.
        options_of: ``sim``'s function from parsed command line to run options.
        stream: Where the progress goes.

    Raises:
        SweepError, MecanumError: A bad run (nothing started), or Ray cannot start.
    """
    planned = check_runs(runs, sim_parser, options_of)
    out_dir = settings.out_dir.resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    journal = Journal(out_dir / JOURNAL_NAME)
    done = journal.load()
    ids = {r.run_id for r in runs}
    skip = frozenset(
        rid
        for rid, row in done.items()
        if rid in ids and (row.get("status") == "ok" or not settings.retry_failed)
    )
    swept = swept_columns(runs)
    columns = columns_of(runs)
    requests = {
        r.run_id: RunRequest(
            run_id=r.run_id,
            argv=r.argv,
            options=planned[r.run_id][0],
            assignments=planned[r.run_id][1],
            out_dir=str(out_dir / "runs" / r.folder_name(swept)),
            bags=settings.bags,
            figures=settings.figures,
            log_level=settings.log_level,
        )
        for r in runs
    }
    started = now_utc()

    def rewrite_csv(row: dict[str, Any]) -> None:
        done[row["run_id"]] = row
        write_csv(table_rows(runs, done, columns), out_dir / CSV_NAME)

    progress = SweepProgress(stream, len(runs), already_done=len(skip))
    with _stop_on_signals() as stop:
        report = run_sweep(
            runs,
            requests,
            journal,
            options=settings.engine,
            progress=progress,
            row_of=_row_of(requests),
            on_row=rewrite_csv,
            skip=skip,
            stop=stop,
        )
    rows = table_rows(runs, done, columns)
    files: dict[str, Path] = {"results.csv": write_csv(rows, out_dir / CSV_NAME)}
    parquet = write_parquet(rows, out_dir / PARQUET_NAME)
    if parquet is not None:
        files["results.parquet"] = parquet
    groups = summarize(rows, swept)
    (out_dir / SUMMARY_NAME).write_text(format_summary(groups) + "\n", encoding="utf-8")
    files["summary"] = out_dir / SUMMARY_NAME
    if settings.figures and rows:
        from mecanum_bringup.sweep.figures import write_sweep_figures  # noqa: PLC0415

        files.update(write_sweep_figures(rows, swept, out_dir / "figures"))
    failed = sum(1 for r in rows if r["status"] != "ok")
    files["sweep.json"] = write_sweep_json(
        out_dir / SWEEP_JSON_NAME,
        {
            "engine": "ray",
            "ray_version": report.ray_version,
            "workers": report.workers,
            "address": settings.engine.address,
            "runs": len(runs),
            "ok": len(rows) - failed,
            "failed": failed,
            "not_run": len(runs) - len(rows),
            "ran_now": report.ran,
            "skipped": report.skipped,
            "interrupted": report.interrupted,
            "wall_s": report.wall_s,
            "ray_start_s": report.ray_start_s,
            "ray_stop_s": report.ray_stop_s,
            "timeout_s": settings.engine.timeout_s,
            "retries": settings.engine.retries,
            "nodes": list(report.nodes),
            "driver_host": driver_host(),
            "swept": swept,
            "bags": settings.bags,
            "started_utc": started,
            "finished_utc": now_utc(),
        },
    )
    return SweepOutcome(out_dir, rows, swept, groups, report, files, len(runs))


# --- command line ----------------------------------------------------------------------------


def add_engine_options(parser: argparse.ArgumentParser) -> None:
    """``--workers``, ``--address``, ``--timeout``: how the runs are spread (sweep, benchmark)."""
    parser.add_argument(
        "--workers", type=int, help="runs at once (default: the CPU count, or the cluster's CPUs)"
    )
    parser.add_argument(
        "--address",
        help="join this Ray cluster (HOST:PORT of `ray start --head`, or auto); "
        "default: Ray on this machine",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        help=f"wall seconds after which a run is killed and counted as failed "
        f"({DEFAULT_TIMEOUT_S:g})",
    )


def add_sweep_parser(
    sub: argparse._SubParsersAction[argparse.ArgumentParser], sim: argparse.ArgumentParser
) -> argparse.ArgumentParser:
    """Add ``sweep``; its grid options are those of ``sim`` (each taking several values)."""
    parser = sub.add_parser(
        "sweep",
        help="many sim runs (a grid of options, seeds, robot and node parameters) on Ray",
        description="Run the cartesian product of sim options on Ray (locally, or on a cluster "
        "with --address); each run is a `mecanum-bringup sim` run with its own folder. Writes "
        "results.csv, sweep.json, a summary table and figures to --out. Started again with "
        "the same --out it skips the runs already done.",
    )
    parser.add_argument("spec", nargs="?", type=Path, help="sweep YAML (grid: option: [values])")
    grid = parser.add_argument_group("grid: any option of `mecanum-bringup sim`, several values")
    for info in sim_options(sim).values():
        if not info.takes_value:
            continue  # a switch: set it in the YAML (lockstep: true)
        flags = [info.flag] + ([f"--{SEED_ALIAS}"] if info.dest == "seed" else [])
        choices = f" ({' | '.join(info.choices)})" if info.choices else ""
        grid.add_argument(
            *flags,
            dest=f"grid_{info.dest}",
            nargs="+",
            metavar="V",
            help=f"{info.help or info.dest}{choices}"
            + ("; also a range A-B" if info.check is int else ""),
        )
    grid.add_argument(
        "--set",
        dest="grid_set",
        action="append",
        default=[],
        metavar="KEY=V1,V2",
        help="robot YAML field or NODE.PARAMETER with one or more values; repeatable",
    )
    add_engine_options(parser)
    parser.add_argument("--out", type=Path, help="sweep folder (default: runs/<time>-sweep)")
    parser.add_argument("--no-bags", action="store_true", help="delete each bag once analysed")
    parser.add_argument("--no-figures", action="store_true", help="no PNG figures")
    parser.add_argument(
        "--retry-failed", action="store_true", help="run again the runs recorded as failed"
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="nodes' info logs in run.log")
    parser.set_defaults(sim_parser=sim)
    return parser


def runs_from_args(args: argparse.Namespace) -> tuple[list[SweepRun], dict[str, Any]]:
    """The runs of ``mecanum-bringup sweep`` (the command line's axes replace the file's).

    Returns:
        The runs and the sweep file's settings (workers, address, out, timeout_s, bags, figures).

    Raises:
        SweepError: A bad sweep file or axis.
    """
    options = sim_options(args.sim_parser)
    data: dict[str, Any] = {}
    grids = [Grid((), ())]
    if args.spec is not None:
        data = load_spec_file(args.spec)
        grids = grids_from_spec(data, options, where=str(args.spec))
    columns: dict[str, tuple[str, ...]] = {}
    for dest, info in options.items():
        values = getattr(args, f"grid_{dest}", None)
        if values:
            columns[dest] = expand_values(dest, values, integer=info.check is int)
    sets: dict[str, tuple[str, ...]] = {}
    for item in args.grid_set:
        key, sep, values = item.partition("=")
        if not sep or not key.strip():
            msg = f"--set wants KEY=V1[,V2...], got {item!r}"
            raise SweepError(msg)
        sets[key.strip()] = expand_values(key, split_values(values), integer=False)
    grids = [g.replaced(columns, sets) for g in grids]
    return expand(grids, options), data


def _setting(cli: Any, data: Mapping[str, Any], key: str, default: Any) -> Any:
    if cli is not None:
        return cli
    return data.get(key, default)


def print_outcome(outcome: SweepOutcome, out: TextIO, *, summary: bool = True) -> None:
    """The summary table (unless ``summary`` is False), the counts and where the files are."""
    report = outcome.report
    if summary:
        print(format_summary(outcome.groups), file=out)
    print(
        f"{len(outcome.rows)} of {outcome.total} runs "
        f"recorded ({outcome.failed} failed, {report.ran} run now, {report.skipped} done "
        f"before) in {report.wall_s:.1f} s wall on {report.workers} worker(s), "
        f"Ray {report.ray_version}",
        file=out,
    )
    for name, path in outcome.files.items():
        print(f"{name + ':':<18}{path}", file=out)
    print(f"{'runs:':<18}{outcome.out_dir / 'runs'}", file=out)
    if report.interrupted:
        print(
            f"interrupted: start the same command with --out {outcome.out_dir} to finish",
            file=out,
        )


def exit_code(outcome: SweepOutcome) -> int:
    """130 if interrupted, 1 if a run failed, else 0."""
    if outcome.report.interrupted:
        return 130
    return 1 if outcome.failed else 0


def sweep_command(args: argparse.Namespace, out: TextIO, *, options_of: OptionsOf) -> int:
    """``mecanum-bringup sweep`` (``options_of``: as for :func:`run_sweep_runs`)."""
    runs, data = runs_from_args(args)
    out_dir = Path(_setting(args.out, data, "out", None) or default_out_dir("sweep"))
    engine = EngineOptions(
        workers=_setting(args.workers, data, "workers", None),
        address=_setting(args.address, data, "address", None),
        timeout_s=float(_setting(args.timeout, data, "timeout_s", DEFAULT_TIMEOUT_S)),
    )
    settings = SweepSettings(
        out_dir=out_dir,
        engine=engine,
        bags=not args.no_bags and bool(data.get("bags", True)),
        figures=not args.no_figures and bool(data.get("figures", True)),
        retry_failed=args.retry_failed,
        log_level="info" if args.verbose else "warn",
    )
    print(
        f"mecanum-bringup sweep: {len(runs)} runs, swept: "
        f"{', '.join(swept_columns(runs)) or 'nothing'} -> {out_dir}",
        file=sys.stderr,
    )
    outcome = run_sweep_runs(runs, args.sim_parser, settings, options_of=options_of)
    print_outcome(outcome, out)
    return exit_code(outcome)
