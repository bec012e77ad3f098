"""A wall-clock watch over the tracker's odometry stream, for the log only (pure).

On sim time the clock stops with the odometry (a dead link, a killed simulator), and the
tracker's own watchdog with it; this watch runs on a steady clock and says what the tracker is
waiting for, when the stream comes back, and when its stamps go back (its source restarted).
"""

from __future__ import annotations

import math
from typing import NamedTuple


class LogLines(NamedTuple):
    """Lines to log: ``info`` and ``warnings``."""

    info: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()


class OdometryWatch:
    """Watches arrivals of one odometry topic on a steady clock.

    Args:
        topic: The odometry topic's name (for the messages).
        timeout_s: Silence after which the stream is reported missing, s.
        now_s: Steady-clock time at construction, s.
    """

    def __init__(self, topic: str, timeout_s: float, *, now_s: float) -> None:
        self.topic = topic
        self.timeout_s = timeout_s
        self._received_s = now_s
        self._last_stamp_s = -math.inf
        self._silent = False

    def on_message(self, stamp_s: float, *, now_s: float) -> LogLines:
        """Note one message (its stamp, the steady-clock time it came in)."""
        info: tuple[str, ...] = ()
        warnings: tuple[str, ...] = ()
        if self._silent:
            gap = now_s - self._received_s
            info = (f"odometry on {self.topic} again after {gap:.1f} s",)
            self._silent = False
        if stamp_s < self._last_stamp_s:
            warnings = (
                f"odometry stamps went back from {self._last_stamp_s:.3f} s to {stamp_s:.3f} s: "
                "its source restarted",
            )
        self._last_stamp_s = stamp_s
        self._received_s = now_s
        return LogLines(info, warnings)

    def check(self, *, now_s: float, expecting: bool) -> LogLines:
        """A warning, once per silence, when the stream is missing while ``expecting`` it."""
        age = now_s - self._received_s
        if not expecting or age <= self.timeout_s or self._silent:
            return LogLines()
        self._silent = True
        return LogLines(warnings=(f"no odometry on {self.topic} for {age:.1f} s: waiting for it",))
