"""Start the firmware's ``virtual_opencr`` on a pty for a test, and stop it again."""

from __future__ import annotations

import os
import select
import signal
import subprocess
from collections.abc import Sequence
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
# MECANUM_VIRTUAL_OPENCR may point at another build of the same program.
BINARY = Path(os.environ.get("MECANUM_VIRTUAL_OPENCR", REPO / "firmware/build/virtual_opencr"))


def require_binary() -> Path:
    """The built ``virtual_opencr``; skip with the build command when it is not built."""
    if not BINARY.is_file():
        pytest.skip(
            f"{BINARY} is not built: cmake -S firmware -B firmware/build -DCMAKE_BUILD_TYPE=Release"
            " && cmake --build firmware/build -j2"
        )
    return BINARY


class VirtualOpenCR:
    """One ``virtual_opencr --pty`` process; :attr:`path` is its slave pty."""

    def __init__(self, *args: str, startup_timeout_s: float = 5.0) -> None:
        binary = require_binary()
        self.stderr_text = ""
        self.process = subprocess.Popen(
            [str(binary), "--pty", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert self.process.stdout is not None
        ready, _, _ = select.select([self.process.stdout], [], [], startup_timeout_s)
        line = self.process.stdout.readline().strip() if ready else ""
        if not line.startswith("/dev/"):
            self.stop()
            msg = (
                f"virtual_opencr printed {line!r} within {startup_timeout_s} s, not a pty path; "
                f"stderr: {self.stderr_text.strip()!r}"
            )
            raise RuntimeError(msg)
        self.path = line

    def signal(self, signum: int = signal.SIGUSR1) -> None:
        self.process.send_signal(signum)

    def stop(self) -> None:
        """Kill the process (as an unplugged USB cable would stop the board answering)."""
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait(timeout=5.0)
        if self.process.stderr is not None and not self.process.stderr.closed:
            self.stderr_text = self.process.stderr.read()
        for stream in (self.process.stdout, self.process.stderr):
            if stream is not None:
                stream.close()


def start(args: Sequence[str] = ()) -> VirtualOpenCR:
    return VirtualOpenCR(*args)


def symlink_to(link: Path, target: str) -> None:
    """Point ``link`` at ``target`` atomically (replace an old link)."""
    tmp = link.with_name(link.name + ".new")
    if tmp.is_symlink():
        tmp.unlink()
    tmp.symlink_to(target)
    tmp.replace(link)
