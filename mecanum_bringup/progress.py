"""A progress line for long runs: simulated time against the trajectory's duration, and speed."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TextIO


class ProgressBar:
    """Redraws one line on a terminal; on a pipe or file, prints a line every 10 %.

    Args:
        stream: Where to write (stderr, usually).
        total_s: Simulated seconds the run will take (all laps).
        width: Characters of the bar.
        min_interval_s: Least wall time between two redraws on a terminal.
        clock: Wall clock, s (injected for tests).
    """

    def __init__(
        self,
        stream: TextIO,
        total_s: float,
        *,
        width: int = 30,
        min_interval_s: float = 0.2,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._stream = stream
        self._total_s = max(total_s, 1e-9)
        self._width = width
        self._min_interval_s = min_interval_s
        self._clock = clock
        self._start_wall = clock()
        self._last_draw = -float("inf")
        self._last_decile = -1
        self._tty = bool(getattr(stream, "isatty", lambda: False)())
        self._drawn = False
        self._last_line = ""

    def line(self, sim_s: float, state: str) -> str:
        """The text of the progress line for ``sim_s`` simulated seconds."""
        fraction = min(max(sim_s / self._total_s, 0.0), 1.0)
        filled = round(fraction * self._width)
        wall = max(self._clock() - self._start_wall, 1e-9)
        return (
            f"[{'#' * filled}{'.' * (self._width - filled)}] {fraction * 100:5.1f} %  "
            f"sim {sim_s:7.2f} / {self._total_s:.2f} s  {sim_s / wall:6.1f}x real time  {state}"
        )

    def update(self, sim_s: float, state: str) -> None:
        """Show progress (cheap to call often: redraws are rate-limited)."""
        now = self._clock()
        if self._tty:
            if now - self._last_draw < self._min_interval_s:
                return
            self._stream.write("\r" + self.line(sim_s, state))
            self._drawn = True
        else:
            decile = int(10 * min(max(sim_s / self._total_s, 0.0), 1.0))
            if decile <= self._last_decile:
                return
            self._last_decile = decile
            self._last_line = self.line(sim_s, state)
            self._stream.write(self._last_line + "\n")
        self._stream.flush()
        self._last_draw = now

    def finish(self, sim_s: float, state: str) -> None:
        """Draw the final state and end the line."""
        text = self.line(sim_s, state)
        if not self._tty and text == self._last_line:
            return  # the last 10 % line said it already
        self._stream.write(("\r" + text + "\n") if self._tty else (text + "\n"))
        self._stream.flush()
