"""The sweep on Ray: each run one Ray task; time-outs, one retry, the journal, Ctrl-C.

Without an address Ray starts on this machine with ``workers`` CPUs (``ray.init(address=
"local")``: never a cluster someone else started here); with one it joins that cluster, whose
CPUs are then the workers. Each task asks for one CPU, so Ray places at most one run per CPU on
every node. The driver keeps exactly as many tasks in flight as there are workers, so a task
starts when it is submitted and its time-out can be counted from then: a run still going after
``timeout_s`` is killed (``ray.cancel(force=True)`` ends its worker process, and with it
anything stuck in C code) and counts as failed. A failed attempt, whatever the cause (the run's
own error, a crashed worker, a time-out), is retried once; its final outcome goes to the
journal, and the sweep goes on.
"""

from __future__ import annotations

import os
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from mecanum_bringup.sweep.progress import SweepProgress
from mecanum_bringup.sweep.results import Journal
from mecanum_bringup.sweep.spec import SweepError, SweepRun
from mecanum_bringup.sweep.task import RunOutcome, RunRequest, execute

OBJECT_STORE_BYTES = 256 * 1024 * 1024
"""A run returns a few numbers: Ray's shared-memory store needs little (its floor is 75 MB)."""


@dataclass(frozen=True)
class EngineOptions:
    """How to run the sweep.

    Attributes:
        workers: Runs at once (None: this machine's CPU count, or the cluster's CPUs).
        address: A Ray cluster to join (``HOST:PORT`` or ``auto``); None: Ray on this machine.
        timeout_s: Wall time after which a run is killed and counted as failed, s.
        retries: Further attempts at a failed run.
    """

    workers: int | None = None
    address: str | None = None
    timeout_s: float = 600.0
    retries: int = 1

    def __post_init__(self) -> None:
        if self.workers is not None and self.workers < 1:
            msg = f"--workers must be >= 1, got {self.workers}"
            raise SweepError(msg)
        if not self.timeout_s > 0:
            msg = f"--timeout must be > 0 s, got {self.timeout_s}"
            raise SweepError(msg)


@dataclass(frozen=True)
class EngineReport:
    """What the engine did in this invocation.

    Attributes:
        ray_version: Ray's version.
        workers: Runs that could run at once.
        ran: Runs finished now (ok or failed).
        failed: Of those, failed.
        skipped: Runs found in the journal and not run again.
        interrupted: Ctrl-C (or SIGTERM) ended the sweep early.
        wall_s: Wall time of this invocation from Ray's start, s.
        ray_start_s: Wall time Ray took to start or join, s.
        ray_stop_s: Wall time Ray took to shut down (or leave the cluster), s; in ``wall_s``.
        nodes: Ray node ids that ran at least one run.
    """

    ray_version: str
    workers: int
    ran: int
    failed: int
    skipped: int
    interrupted: bool
    wall_s: float
    ray_start_s: float
    ray_stop_s: float
    nodes: tuple[str, ...]


def _remote_execute(request: RunRequest) -> RunOutcome:
    """The Ray task: :func:`execute`, plus the id of the node it ran on."""
    import ray  # noqa: PLC0415 (the worker has it: it is a Ray worker)

    outcome = execute(request)
    return replace(outcome, node_id=ray.get_runtime_context().get_node_id())


def _start_ray(options: EngineOptions) -> int:
    import ray  # noqa: PLC0415 (an extra: pip install -e '.[sweep]')

    if options.address:
        ray.init(address=options.address, log_to_driver=False)
        cpus = max(int(ray.cluster_resources().get("CPU", 1)), 1)
        # More in flight than CPUs would only queue in Ray, and a queued run's time-out runs.
        return min(options.workers or cpus, cpus)
    workers = options.workers or os.cpu_count() or 1
    ray.init(
        address="local",
        num_cpus=workers,
        include_dashboard=False,
        log_to_driver=False,
        object_store_memory=OBJECT_STORE_BYTES,
    )
    return workers


def _failure_reason(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    first = next((ln for ln in text if ln.strip()), "")
    return f"{type(err).__name__}: {first}"[:500]


#: Tasks submitted beyond the free slots: a finished worker finds its next run already queued
#: at Ray's scheduler instead of waiting for this loop to see the result and submit.
QUEUED_AHEAD = 1


@dataclass
class _InFlight:
    run: SweepRun
    attempt: int
    started: float | None  # None: queued behind busy workers (its time-out has not begun)
    reasons: list[str]


class _Driver:
    """The submission loop's state: tasks in flight, counts, nodes seen."""

    def __init__(
        self,
        task: Any,
        requests: Mapping[str, RunRequest],
        journal: Journal,
        *,
        options: EngineOptions,
        progress: SweepProgress,
        row_of: Callable[[SweepRun, RunOutcome, int, str], dict[str, Any]],
        on_row: Callable[[dict[str, Any]], None] | None,
    ) -> None:
        self.task = task
        self.requests = requests
        self.journal = journal
        self.options = options
        self.progress = progress
        self.row_of = row_of
        self.on_row = on_row
        self.in_flight: dict[Any, _InFlight] = {}
        self.slots = 1
        self.ran = 0
        self.failed = 0
        self.nodes: dict[str, None] = {}

    @property
    def running(self) -> int:
        """Attempts on a worker (the others are queued)."""
        return sum(entry.started is not None for entry in self.in_flight.values())

    def submit(self, run: SweepRun, attempt: int = 1, reasons: list[str] | None = None) -> None:
        ref = self.task.remote(self.requests[run.run_id])
        started = time.monotonic() if self.running < self.slots else None
        self.in_flight[ref] = _InFlight(run, attempt, started, reasons or [])

    def _start_queued(self) -> None:
        """A worker is free: the oldest queued attempt is now running (its time-out starts)."""
        for entry in self.in_flight.values():  # in submission order
            if self.running >= self.slots:
                return
            if entry.started is None:
                entry.started = time.monotonic()

    def settle(self, entry: _InFlight, outcome: RunOutcome | None, reason: str) -> None:
        """One attempt ended: retry it, or journal its final outcome."""
        ok = outcome is not None and outcome.status == "ok"
        reasons = entry.reasons if ok else [*entry.reasons, reason]
        if not ok and entry.attempt <= self.options.retries:
            self.progress.note(
                f"attempt {entry.attempt} of {entry.run.run_id} failed ({reason}); retrying"
            )
            self.submit(entry.run, entry.attempt + 1, reasons)
            return
        if outcome is None:
            outcome = RunOutcome(run_id=entry.run.run_id, status="failed", reason=reason)
        if outcome.node_id:
            self.nodes[outcome.node_id] = None
        final = "" if ok else "; ".join(f"attempt {i + 1}: {r}" for i, r in enumerate(reasons))
        row = self.row_of(entry.run, outcome, entry.attempt, final)
        self.journal.append(row)
        self.ran += 1
        self.failed += 0 if ok else 1
        if self.on_row is not None:
            self.on_row(row)
        label = Path(self.requests[entry.run.run_id].out_dir).name
        self.progress.run_finished(ok=ok, label=label, running=len(self.in_flight))

    def collect(self, ready: Sequence[Any]) -> None:
        """Settle the attempts whose tasks returned (or whose workers died)."""
        import ray  # noqa: PLC0415

        for ref in ready:
            entry = self.in_flight.pop(ref)
            self._start_queued()
            try:
                outcome: RunOutcome = ray.get(ref)
            except ray.exceptions.RayError as err:  # a crashed or lost worker
                self.settle(entry, None, _failure_reason(err))
                continue
            self.settle(entry, outcome, outcome.reason or outcome.status)

    def expire(self) -> None:
        """Kill the attempts that ran longer than the time-out."""
        import ray  # noqa: PLC0415

        now = time.monotonic()
        for ref, entry in list(self.in_flight.items()):
            if entry.started is not None and now - entry.started > self.options.timeout_s:
                ray.cancel(ref, force=True)  # ends the worker process: stuck C code too
                del self.in_flight[ref]
                self._start_queued()
                self.settle(entry, None, f"timed out after {self.options.timeout_s:g} s")


def run_sweep(
    runs: Sequence[SweepRun],
    requests: Mapping[str, RunRequest],
    journal: Journal,
    *,
    options: EngineOptions,
    progress: SweepProgress,
    row_of: Callable[[SweepRun, RunOutcome, int, str], dict[str, Any]],
    on_row: Callable[[dict[str, Any]], None] | None = None,
    skip: frozenset[str] = frozenset(),
    stop: threading.Event | None = None,
) -> EngineReport:
    """Run every run not in ``skip`` as a Ray task; journal each final outcome.

    Args:
        runs: The sweep's runs, in order.
        requests: run_id -> what the worker gets.
        journal: Where final outcomes go, one line each, as they come.
        options: Workers, address, time-out, retries.
        progress: The progress line.
        row_of: Builds the journal row from (run, outcome, attempts, reason).
        on_row: Called after each journal line (e.g. to rewrite ``results.csv``).
        skip: Run ids already done (an earlier invocation).
        stop: Set (by a signal handler) to stop: in-flight runs are cancelled, the report says
            interrupted. A flag, not a KeyboardInterrupt, which Ray defers inside its calls
            and once lost (a Ctrl-C during a task submission, the sweep ran to its end).

    Raises:
        SweepError: Ray is not installed or cannot start or join.
    """
    try:
        import ray  # noqa: PLC0415
    except ImportError as err:
        msg = "the sweep runs on Ray, which is not installed: pip install -e '.[sweep]'"
        raise SweepError(msg) from err

    t0 = time.monotonic()
    try:
        slots = _start_ray(options)
    except (ConnectionError, RuntimeError, ValueError) as err:
        msg = f"cannot start or join Ray on {options.address or 'this machine'}: {err}"
        raise SweepError(msg) from err
    ray_start_s = time.monotonic() - t0
    task = ray.remote(num_cpus=1, max_retries=0)(_remote_execute)
    driver = _Driver(
        task, requests, journal, options=options, progress=progress, row_of=row_of, on_row=on_row
    )
    driver.slots = slots
    pending = deque(r for r in runs if r.run_id not in skip)
    interrupted = False
    stop = stop or threading.Event()
    try:
        try:
            while (pending or driver.in_flight) and not stop.is_set():
                while pending and len(driver.in_flight) < slots + QUEUED_AHEAD:
                    driver.submit(pending.popleft())
                progress.started(driver.running)
                ready, _ = ray.wait(list(driver.in_flight), num_returns=1, timeout=0.5)
                driver.collect(ready)
                driver.expire()
        except KeyboardInterrupt:
            stop.set()
        if stop.is_set() and (pending or driver.in_flight):
            interrupted = True
            for ref in driver.in_flight:
                ray.cancel(ref, force=True)
    finally:
        progress.close()
        stopping = time.monotonic()
        ray.shutdown()
        ray_stop_s = time.monotonic() - stopping
    return EngineReport(
        ray_version=ray.__version__,
        workers=slots,
        ran=driver.ran,
        failed=driver.failed,
        skipped=len(skip & {r.run_id for r in runs}),
        interrupted=interrupted,
        wall_s=time.monotonic() - t0,
        ray_start_s=ray_start_s,
        ray_stop_s=ray_stop_s,
        nodes=tuple(driver.nodes),
    )


def now_utc() -> str:
    """ISO time stamp for the journal and ``sweep.json``."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def driver_host() -> str:
    """The driver's host name."""
    return socket.gethostname()
