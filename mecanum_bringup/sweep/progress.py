"""The sweep's progress line: runs done and failed, runs in flight, elapsed time and ETA."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TextIO


def _duration(seconds: float) -> str:
    seconds = max(seconds, 0.0)
    if seconds < 60:
        return f"{seconds:.0f} s"
    minutes, secs = divmod(round(seconds), 60)
    if minutes < 60:
        return f"{minutes}m{secs:02d}s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m"


class SweepProgress:
    """Redraws one line on a terminal; on a pipe or file, prints a line per finished run.

    The ETA is the runs left times the wall time per run finished so far in this sweep (runs
    done in an earlier, interrupted invocation are counted as done but not as time).

    Args:
        stream: Where to write (stderr, usually).
        total: Runs in the sweep.
        already_done: Runs found done in an earlier invocation (skipped now).
        clock: Wall clock, s (injected for tests).
    """

    def __init__(
        self,
        stream: TextIO,
        total: int,
        *,
        already_done: int = 0,
        width: int = 30,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._stream = stream
        self._total = max(total, 1)
        self._skipped = already_done
        self._width = width
        self._clock = clock
        self._start = clock()
        self._tty = bool(getattr(stream, "isatty", lambda: False)())
        self.ok = 0
        self.failed = 0
        self.running = 0

    @property
    def finished(self) -> int:
        """Runs finished in this invocation (ok or failed)."""
        return self.ok + self.failed

    def eta_s(self) -> float | None:
        """Wall seconds left at the rate seen so far, or None before the first run ends."""
        if self.finished == 0:
            return None
        left = self._total - self._skipped - self.finished
        return left * (self._clock() - self._start) / self.finished

    def line(self) -> str:
        """The text of the progress line."""
        done = self._skipped + self.finished
        filled = round(self._width * done / self._total)
        eta = self.eta_s()
        skipped = f"  ({self._skipped} done before)" if self._skipped else ""
        return (
            f"[{'#' * filled}{'.' * (self._width - filled)}] {done}/{self._total} runs  "
            f"ok {self.ok}  failed {self.failed}  running {self.running}  "
            f"{_duration(self._clock() - self._start)}  "
            f"ETA {'--' if eta is None else _duration(eta)}{skipped}"
        )

    def _draw(self, note: str = "") -> None:
        if self._tty:
            self._stream.write("\r\033[K" + self.line())
        else:
            self._stream.write(self.line() + (f"  {note}" if note else "") + "\n")
        self._stream.flush()

    def started(self, running: int) -> None:
        """Runs now in flight (redrawn on a terminal only)."""
        self.running = running
        if self._tty:
            self._draw()

    def run_finished(self, *, ok: bool, label: str, running: int) -> None:
        """One run has its final outcome."""
        if ok:
            self.ok += 1
        else:
            self.failed += 1
        self.running = running
        self._draw(f"{'ok' if ok else 'FAILED'} {label}")

    def note(self, text: str) -> None:
        """A line of its own above the bar (a retry, a time-out)."""
        if self._tty:
            self._stream.write("\r\033[K" + text + "\n")
            self._draw()
        else:
            self._stream.write(text + "\n")
            self._stream.flush()

    def close(self) -> None:
        """End the line."""
        if self._tty:
            self._stream.write("\n")
            self._stream.flush()
