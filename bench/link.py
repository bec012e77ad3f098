"""Link benchmark: full poll cycles per second against the virtual OpenCR over a pty.

One cycle is what ``mecanum_hw`` does at 100 Hz: one WRITE of the goal block (heartbeat + four
wheel speeds) and one READ of the poll block. The bench starts ``firmware/build/virtual_opencr
--pty`` (or talks to ``--port``, e.g. a real OpenCR), runs cycles back to back for ``--seconds``,
and reports cycles/s, the cycle latency, the bytes per cycle both ways, and the cycle rate the
same bytes would allow at 115200 baud (10 bits per byte, request and answer in turn).
The last line of the output is a JSON object with the figures.

    .venv/bin/python bench/link.py --seconds 5
"""

from __future__ import annotations

import argparse
import json
import select
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from mecanum_hw.errors import HwError
from mecanum_hw.opencr import OpenCR, open_serial

REPO = Path(__file__).resolve().parents[1]
DEFAULT_BINARY = REPO / "firmware" / "build" / "virtual_opencr"
TARGET_CYCLES_PER_S = 200.0  # 100 Hz with 2x headroom


def start_virtual_opencr(
    binary: Path, *, timeout_s: float = 5.0
) -> tuple[subprocess.Popen[str], str]:
    """Start ``binary --pty``; return the process and the pty path it printed first."""
    if not binary.is_file():
        msg = (
            f"{binary} not found; build it: cmake -S firmware -B firmware/build "
            "-DCMAKE_BUILD_TYPE=Release && cmake --build firmware/build -j2"
        )
        raise SystemExit(f"error: {msg}")
    process = subprocess.Popen([str(binary), "--pty"], stdout=subprocess.PIPE, text=True)
    assert process.stdout is not None
    ready, _, _ = select.select([process.stdout], [], [], timeout_s)
    line = process.stdout.readline().strip() if ready else ""
    if not line.startswith("/dev/"):
        process.kill()
        raise SystemExit(f"error: {binary} printed {line!r} within {timeout_s} s, not a pty path")
    return process, line


def run(port_path: str, *, seconds: float, baud_for_estimate: int) -> dict[str, object]:
    """Run back-to-back cycles for ``seconds``; return the figures."""
    client = OpenCR(open_serial(port_path), response_timeout_s=0.05, retries=0)
    try:
        client.ping()
        client.set_cmd_timeout_ms(500)
        sent0, received0 = client.stats.bytes_sent, client.stats.bytes_received
        latencies: list[float] = []
        failures = 0
        goals = np.array([1.0, -1.0, 2.0, -2.0])
        start = time.perf_counter()
        heartbeat = 0
        while (now := time.perf_counter()) - start < seconds:
            heartbeat += 1
            try:
                client.cycle(goals, heartbeat)
            except HwError:
                failures += 1
                continue
            latencies.append(time.perf_counter() - now)
        elapsed = time.perf_counter() - start
        cycles = heartbeat
        bytes_out = (client.stats.bytes_sent - sent0) / max(cycles, 1)
        bytes_in = (client.stats.bytes_received - received0) / max(cycles, 1)
        client.write_goals(np.zeros(4), heartbeat + 1)
    finally:
        client.close()
    per_cycle = bytes_out + bytes_in
    lat_ms = np.array(latencies) * 1e3
    return {
        "port": port_path,
        "seconds": round(elapsed, 3),
        "cycles": cycles,
        "failed_cycles": failures,
        "cycles_per_s": round(len(latencies) / elapsed, 1),
        "target_cycles_per_s": TARGET_CYCLES_PER_S,
        "meets_target": len(latencies) / elapsed >= TARGET_CYCLES_PER_S,
        "latency_ms_p50": round(float(np.percentile(lat_ms, 50)), 3) if lat_ms.size else None,
        "latency_ms_p99": round(float(np.percentile(lat_ms, 99)), 3) if lat_ms.size else None,
        "bytes_out_per_cycle": round(bytes_out, 2),
        "bytes_in_per_cycle": round(bytes_in, 2),
        "estimate_baud": baud_for_estimate,
        "max_cycles_per_s_at_estimate_baud": round(baud_for_estimate / 10.0 / per_cycle, 1),
        "bad_frames": client.stats.bad_frames,
        "timeouts": client.stats.timeouts,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="run time, s (default 3)")
    parser.add_argument(
        "--port", help="talk to this serial port instead of starting virtual_opencr"
    )
    parser.add_argument("--binary", type=Path, default=DEFAULT_BINARY, help="virtual_opencr path")
    parser.add_argument(
        "--estimate-baud",
        type=int,
        default=115200,
        help="baud rate for the computed cycle-rate figure (default 115200, the thesis's link)",
    )
    args = parser.parse_args(argv)
    if not args.seconds > 0.0:
        parser.error(f"--seconds must be > 0, got {args.seconds}")
    process = None
    port = args.port
    if port is None:
        process, port = start_virtual_opencr(args.binary)
    try:
        figures = run(port, seconds=args.seconds, baud_for_estimate=args.estimate_baud)
    except HwError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    finally:
        if process is not None:
            process.kill()
            process.wait()
    print(f"device               {figures['port']}")
    print(f"full poll cycles/s   {figures['cycles_per_s']} (target >= {TARGET_CYCLES_PER_S:g})")
    print(f"cycle latency p50/99 {figures['latency_ms_p50']} / {figures['latency_ms_p99']} ms")
    print(
        f"bytes per cycle      {figures['bytes_out_per_cycle']} out, "
        f"{figures['bytes_in_per_cycle']} in"
    )
    print(
        f"max cycles/s at {args.estimate_baud} baud (10 bits/byte): "
        f"{figures['max_cycles_per_s_at_estimate_baud']}"
    )
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
