"""libFuzzer run of the firmware's packet parser and answer path, bounded in time.

Builds ``firmware/fuzz/fuzz_parser.cpp`` with clang++ (``-fsanitize=fuzzer,address,undefined``,
UBSan fatal), runs it for FUZZ_SECONDS (env ``MECANUM_FUZZ_SECONDS``, default 20) from the seed
corpus, and fails on any crash, sanitizer report or broken oracle (see the target's comment).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from helpers.firmware import CORE, FIRMWARE, HOST, run

CLANG = shutil.which("clang++")
FUZZ_SECONDS = int(os.environ.get("MECANUM_FUZZ_SECONDS", "20"))


@pytest.mark.slow
def test_fuzz_parser_finds_no_crash(tmp_path: Path) -> None:
    assert CLANG is not None, "no clang++ for libFuzzer: apt-get install clang libclang-rt-14-dev"
    binary = tmp_path / "fuzz_parser"
    run(
        [
            CLANG,
            "-std=c++17",
            "-g",
            "-O1",
            "-fsanitize=fuzzer,address,undefined",
            "-fno-sanitize-recover=all",
            f"-I{CORE.parent}",
            f"-I{HOST}",
            str(FIRMWARE / "fuzz" / "fuzz_parser.cpp"),
            *map(str, sorted(CORE.glob("*.cpp"))),
            str(HOST / "sim_xl430.cpp"),
            "-o",
            str(binary),
        ],
        timeout_s=240,
    )
    corpus = tmp_path / "corpus"
    shutil.copytree(FIRMWARE / "fuzz" / "corpus", corpus)
    proc = subprocess.run(
        [
            str(binary),
            f"-max_total_time={FUZZ_SECONDS}",
            "-timeout=10",
            "-rss_limit_mb=2048",
            "-print_final_stats=1",
            f"-artifact_prefix={tmp_path}/",
            str(corpus),
        ],
        capture_output=True,
        text=True,
        timeout=FUZZ_SECONDS + 120,
        check=False,
        cwd=tmp_path,
    )
    log = proc.stderr + proc.stdout
    reports = [
        line
        for line in log.splitlines()
        if "ERROR: AddressSanitizer" in line
        or "runtime error:" in line
        or "ERROR: libFuzzer" in line
        or "==ERROR" in line
    ]
    assert proc.returncode == 0 and not reports, (
        f"fuzzer failed ({proc.returncode}):\n{log[-4000:]}"
    )
    runs = re.search(r"stat::number_of_executed_units:\s*(\d+)", log)
    assert runs is not None, log[-2000:]
    print(f"fuzz_parser: {runs.group(1)} inputs in {FUZZ_SECONDS} s")
    assert int(runs.group(1)) > 1000, "the fuzzer hardly ran"
