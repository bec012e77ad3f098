"""One run of a sweep, as a worker executes it: ``mecanum-bringup sim`` in this process.

The driver has turned the run's command line into :class:`SimRunOptions` with ``sim``'s own
parser and option function; here its ``--set`` items are applied
(:func:`mecanum_bringup.overrides.apply_overrides`) and :func:`mecanum_bringup.runner.run_sim`
runs it: the code path of ``mecanum-bringup sim``, with the same bag, ``summary.json`` and
figures in the run's folder. The run holds a ROS domain of its own on
this host (:mod:`mecanum_bringup.sweep.domain`), and everything the nodes print goes to
``run.log`` in its folder.

No Ray here: :mod:`mecanum_bringup.sweep.engine` wraps :func:`execute` in a Ray task.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import sys
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mecanum_bringup.overrides import apply_overrides, sim_node_tables
from mecanum_bringup.run_plan import SimRunOptions
from mecanum_bringup.sweep.domain import leased_domain
from mecanum_description.errors import MecanumError

METRICS: tuple[str, ...] = (
    "mean_error_m",
    "max_error_m",
    "rmse_m",
    "cross_track_mean_m",
    "sim_duration_s",
    "wall_duration_s",
)
"""What a run measures, as in its ``summary.json`` (errors against the true pose)."""
LOG_NAME = "run.log"


@dataclass(frozen=True)
class RunRequest:
    """What a worker needs for one run.

    Attributes:
        run_id: The run's id (see :class:`mecanum_bringup.sweep.spec.SweepRun`).
        argv: The ``mecanum-bringup sim`` options of the run (for the record).
        options: The run as ``sim`` makes it of ``argv``, before ``--set``.
        assignments: Its ``--set KEY=VALUE`` items.
        out_dir: The run's folder (absolute); emptied first: it holds at most what an attempt
            that did not finish left.
        bags: Keep the bag (False: delete it once analysed).
        figures: Write the PNG figures.
        log_level: Least severity of the nodes' log lines in ``run.log``.
    """

    run_id: str
    argv: tuple[str, ...]
    options: SimRunOptions
    assignments: tuple[str, ...]
    out_dir: str
    bags: bool = True
    figures: bool = True
    log_level: str = "warn"


@dataclass(frozen=True)
class RunOutcome:
    """How one attempt at a run ended.

    Attributes:
        run_id: The run.
        status: ``ok``, ``failed`` or ``interrupted`` (a signal stopped it).
        reason: Why it failed (empty when ok).
        metrics: :data:`METRICS` -> value (None where the run has none).
        task_wall_s: Wall time of the whole attempt in the worker (set-up, run, analysis), s.
        host: The worker's host name.
        ros_domain: The ROS domain ID the run held.
        node_id: The Ray node that ran it (set by the engine).
    """

    run_id: str
    status: str
    reason: str
    metrics: dict[str, float | None] = field(default_factory=dict)
    task_wall_s: float = 0.0
    host: str = ""
    ros_domain: int | None = None
    node_id: str = ""


@contextlib.contextmanager
def _output_to(path: Path) -> Iterator[None]:
    """Send this process's stdout and stderr (the nodes' C-level logs too) to ``path``."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = (os.dup(1), os.dup(2))
    with path.open("ab") as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def _run(request: RunRequest, out_dir: Path) -> tuple[str, str, dict[str, float | None]]:
    from mecanum_bringup.runner import run_sim  # noqa: PLC0415 (loads rclpy)

    options = apply_overrides(
        request.options, request.assignments, out_dir, tables=sim_node_tables()
    )
    result = run_sim(
        options,
        out_dir,
        stream=sys.stderr,
        show_progress=False,
        figures=request.figures,
        log_level=request.log_level,
    )
    metrics: dict[str, float | None] = dict.fromkeys(METRICS)
    metrics["wall_duration_s"] = result.wall_duration_s
    if result.analysis is not None:
        e = result.analysis.errors
        metrics.update(
            mean_error_m=float(e.mean_m),
            max_error_m=float(e.max_m),
            rmse_m=float(e.rmse_m),
            cross_track_mean_m=float(e.cross_track_mean_m),
            sim_duration_s=float(result.analysis.sim_duration_s),
        )
    if not request.bags and result.bag.exists():
        shutil.rmtree(result.bag)
    if result.interrupted is not None:
        return "interrupted", f"stopped by {result.interrupted}", metrics
    if result.analysis is None:
        return "failed", f"too little data for an analysis (tracker {result.state})", metrics
    if result.state != "done":
        return "failed", f"the tracker ended {result.state}, not done", metrics
    return "ok", "", metrics


def execute(request: RunRequest) -> RunOutcome:
    """Run one sweep run in this process and say how it ended (it never raises for the run).

    A run's own failure (bad trajectory file, stuck graph, a node's exception) is its outcome,
    not the worker's: the message is the reason, the traceback goes to ``run.log``.
    """
    start = time.monotonic()
    out_dir = Path(request.out_dir)
    if out_dir.exists():
        shutil.rmtree(out_dir)
    out_dir.mkdir(parents=True)
    host = socket.gethostname()
    domain: int | None = None
    status, reason, metrics = "failed", "", dict.fromkeys(METRICS)
    with _output_to(out_dir / LOG_NAME):
        try:
            with leased_domain() as domain:
                status, reason, metrics = _run(request, out_dir)
        except (MecanumError, ValueError, OSError) as err:
            reason = str(err) or type(err).__name__
            traceback.print_exc()
        except Exception as err:
            reason = f"{type(err).__name__}: {err}"
            traceback.print_exc()
    return RunOutcome(
        run_id=request.run_id,
        status=status,
        reason=reason,
        metrics=metrics,
        task_wall_s=time.monotonic() - start,
        host=host,
        ros_domain=domain,
    )
