"""bench/link.py runs against virtual_opencr and ends with its figures as JSON."""

from __future__ import annotations

import json
import subprocess
import sys

from helpers.virtual_opencr import REPO, require_binary


def test_link_bench_reports_measured_figures() -> None:
    binary = require_binary()
    result = subprocess.run(
        [sys.executable, str(REPO / "bench/link.py"), "--seconds", "0.5", "--binary", str(binary)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    figures = json.loads(result.stdout.strip().splitlines()[-1])
    assert figures["cycles"] > 10 and figures["failed_cycles"] == 0
    assert figures["cycles_per_s"] > 0.0
    # WRITE of the 20-byte goal block + READ of the 108-byte poll block, and their answers;
    # stuffing may add a byte now and then.
    assert 46.0 <= figures["bytes_out_per_cycle"] < 47.0
    assert 130.0 <= figures["bytes_in_per_cycle"] < 131.0
    per_cycle = figures["bytes_out_per_cycle"] + figures["bytes_in_per_cycle"]
    assert abs(figures["max_cycles_per_s_at_estimate_baud"] - 11520.0 / per_cycle) < 0.1


def test_link_bench_refuses_a_bad_duration() -> None:
    result = subprocess.run(
        [sys.executable, str(REPO / "bench/link.py"), "--seconds", "0"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 2 and "--seconds must be > 0" in result.stderr
