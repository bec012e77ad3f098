"""A wall-clock watch over the tracker's odometry stream, for the log only (pure).

On sim time the clock stops with the odometry (a dead link, a killed simulator), and the
tracker's own watchdog with it; this watch runs on a steady clock and says what the tracker is
waiting for, when the stream comes back, and when its stamps go back (its source restarted).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from typing import Generic, NamedTuple, Protocol, TypeVar

Sample = TypeVar("Sample")


class Logger(Protocol):
    """What :meth:`LogLines.emit` needs of a logger (an rclpy node's has it)."""

    def info(self, message: str, /) -> object:
        """Log at info level."""

    def warning(self, message: str, /) -> object:
        """Log at warning level."""


class LogLines(NamedTuple):
    """Lines to log: ``info`` and ``warnings``."""

    info: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()

    def emit(self, logger: Logger) -> None:
        """Log them: ``info`` at info level, ``warnings`` at warning level."""
        for line in self.info:
            logger.info(line)
        for line in self.warnings:
            logger.warning(line)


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


class StartGate(Generic[Sample]):
    """Holds the odometry until the robot hears the tracker's commands, then lets all through.

    Until ``ready()`` (the command handshake) is true, samples are held, not dropped. Paced:
    the newest only (the trajectory starts from it). Lockstep (``keep_all``): every one, in
    order: no new state comes until the simulator's time-out, so the held states must be
    answered (a dropped one was resent, twice in the bag), and the trajectory must start from
    the first state whichever way the start-up went (the drive's start-up probe may have
    answered state 0 already), or two runs would differ.

    Args:
        ready: True once the commands are heard (called until it is, then no more).
        keep_all: Hold every sample (at most :data:`MAX_HELD`, the oldest dropped beyond).
    """

    MAX_HELD = 1000

    def __init__(self, ready: Callable[[], bool], *, keep_all: bool = False) -> None:
        self._ready = ready
        self._keep_all = keep_all
        self.open = False
        self._held: deque[Sample] = deque(maxlen=self.MAX_HELD if keep_all else 1)

    def offer(self, sample: Sample) -> list[Sample]:
        """The samples to take now, in order: ``sample`` (after any held ones), or none."""
        self._held.append(sample)
        return self.poll()

    def poll(self) -> list[Sample]:
        """The held samples to take, once ready (call on a steady clock until :attr:`open`)."""
        if not self._held or not (self.open or self._ready()):
            return []
        self.open = True
        held = list(self._held)
        self._held.clear()
        return held
