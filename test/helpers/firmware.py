"""Paths of the firmware tree, and building ``virtual_opencr`` when a test needs it."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
FIRMWARE = REPO / "firmware"
CORE = FIRMWARE / "opencr_mecanum" / "src" / "mecanum_core"
HOST = FIRMWARE / "host"
BUILD = FIRMWARE / "build"
VIRTUAL_OPENCR = BUILD / "virtual_opencr"


def run(
    cmd: list[str], *, timeout_s: float, cwd: Path | None = None
) -> subprocess.CompletedProcess[str]:
    """Run a command, capturing its output; fail with the output if it fails."""
    proc = subprocess.run(
        cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout_s, check=False
    )
    if proc.returncode != 0:
        msg = f"{' '.join(cmd)} exited {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
        raise AssertionError(msg)
    return proc


def virtual_opencr() -> Path:
    """The host build's ``virtual_opencr``, built with CMake first if it is missing."""
    override = os.environ.get("MECANUM_VIRTUAL_OPENCR")
    if override:
        return Path(override)
    if not VIRTUAL_OPENCR.is_file():
        if shutil.which("cmake") is None:
            raise AssertionError(
                "cmake is not installed: cannot build firmware/build/virtual_opencr"
            )
        run(
            ["cmake", "-S", str(FIRMWARE), "-B", str(BUILD), "-DCMAKE_BUILD_TYPE=Release"],
            timeout_s=120,
        )
        run(["cmake", "--build", str(BUILD), "-j2", "--target", "virtual_opencr"], timeout_s=300)
    return VIRTUAL_OPENCR
