"""Reliability figures: run the reliability tests and print what they measured as one table.

Runs pytest once on the reliability tests (``test/integration/test_rel_*.py``, and the two-host
and fault tests ``test/integration/test_two_hosts.py`` / ``test_faults.py`` where present) plus the
bad-input tests that live with their packages (the firmware parser under libFuzzer, the Python
codec under hypothesis), with ``MECANUM_RELIABILITY_LOG`` naming a temporary file. Every
reliability test appends its figures there as ``RELIABILITY: <name>: <figure>`` lines; this script
reads them back and prints one table: faults survived, bad inputs tried and rejected, messages lost
(must be 0), latency under load, memory growth. The last line of the output is a JSON object with
the test outcomes and every figure. Exit status 1 if a test failed or a message was lost.

    .venv/bin/python bench/reliability.py            # full: 60 s load, 10 min (sim) soak: ~11 min
    .venv/bin/python bench/reliability.py --quick    # 10 s load, 1 min soak, 5 s fuzzing
    .venv/bin/python bench/reliability.py --repeat 10  # the two-host tests 10 times in a row

``--repeat N`` runs the two-host tests of the issue (no loss, 5 % loss each way, 2 s outage; other
tests with ``-- -k ...``) N times, each in a fresh pytest process with nothing rerun, and prints
each run's outcome and figures (mean errors and their ratio to the one-host run, the link's
longest gaps, stalls and DDS retransmissions), then one row per run. Exit status 1 if any run
failed.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
INTEGRATION = REPO / "test" / "integration"
PREFIX = "RELIABILITY: "
# Bad-input tests that live with their packages (they pass or fail; the fuzzer prints its count).
PACKAGE_TESTS = ("test/firmware/test_fuzz.py", "test/hw/test_protocol.py")
FAULT_FILES = frozenset({"test_two_hosts.py", "test_faults.py"})
# The other test_rel_* files are about faults too (e.g. test_rel_serial.py: the port vanishing).
NOT_FAULT_FILES = frozenset(
    {"test_rel_bad_input.py", "test_rel_parameters.py", "test_rel_load.py", *PACKAGE_TESTS}
)
QUICK_ENV = {
    "MECANUM_LOAD_SECONDS": "10",
    "MECANUM_SOAK_SIM_SECONDS": "60",
    "MECANUM_FUZZ_SECONDS": "5",
}

# Table sections, in order; a figure goes to the first section whose pattern its name matches.
SECTIONS: tuple[tuple[str, re.Pattern[str]], ...] = (
    ("Messages lost (must be 0)", re.compile(r"\blost\b", re.IGNORECASE)),
    ("Latency under load", re.compile(r"latency", re.IGNORECASE)),
    ("Memory growth", re.compile(r"memory|\brss\b", re.IGNORECASE)),
    (
        "Bad inputs tried and rejected",
        re.compile(
            r"bad|malformed|garbage|refused|rejected|broken|corrupt|fuzz|cmd_vel messages|out of "
            r"limits",
            re.IGNORECASE,
        ),
    ),
    (
        "Faults survived",
        re.compile(
            r"fault|kill|restart|outage|netem|delay|signal|sigint|sigterm|vanish|unplug|serial|"
            r"time-?out|stop|host|domain",
            re.IGNORECASE,
        ),
    ),
)
OTHER = "Other figures"
# The table's order (the sections above are in the order a name is matched).
DISPLAY = (
    "Faults survived",
    "Bad inputs tried and rejected",
    "Messages lost (must be 0)",
    "Latency under load",
    "Memory growth",
    OTHER,
)
LOST_COUNT = re.compile(r"(\d+) (?:\w+ )?of \d+")


@dataclass(frozen=True)
class Outcome:
    """One test's result from the JUnit XML."""

    file: str
    name: str
    status: str  # passed | failed | skipped
    seconds: float


def reliability_paths() -> list[str]:
    """Test files to run, relative to the repository."""
    own = sorted(INTEGRATION.glob("test_rel_*.py"))
    others = [INTEGRATION / n for n in sorted(FAULT_FILES)]
    files = [*own, *(p for p in others if p.is_file())]
    paths = [str(p.relative_to(REPO)) for p in files]
    return paths + [p for p in PACKAGE_TESTS if (REPO / p).is_file()]


def read_outcomes(junit: Path) -> list[Outcome]:
    """Per-test outcomes from pytest's ``--junitxml`` file."""
    if not junit.is_file():
        return []
    outcomes = []
    for case in ET.parse(junit).getroot().iter("testcase"):  # our own pytest's file
        failed = case.find("failure") is not None or case.find("error") is not None
        skipped = case.find("skipped") is not None
        status = "failed" if failed else "skipped" if skipped else "passed"
        file = case.get("file") or case.get("classname", "").replace(".", "/") + ".py"
        outcomes.append(
            Outcome(Path(file).name, case.get("name", "?"), status, float(case.get("time", 0)))
        )
    return outcomes


def read_figures(log: Path) -> list[tuple[str, str]]:
    """``(name, figure)`` pairs from the reliability log, in the order written."""
    if not log.is_file():
        return []
    figures = []
    for line in log.read_text(encoding="utf-8").splitlines():
        if line.startswith(PREFIX) and ": " in line[len(PREFIX) :]:
            name, figure = line[len(PREFIX) :].split(": ", 1)
            figures.append((name.strip(), figure.strip()))
    return figures


def section_of(name: str) -> str:
    for title, pattern in SECTIONS:
        if pattern.search(name):
            return title
    return OTHER


def messages_lost(figures: list[tuple[str, str]]) -> int | None:
    """Sum of the "N of M" counts of the "lost" figures (None when there is none)."""
    counts = [
        int(m.group(1))
        for name, figure in figures
        if section_of(name) == SECTIONS[0][0] and (m := LOST_COUNT.search(figure))
    ]
    return sum(counts) if counts else None


def format_table(figures: list[tuple[str, str]], outcomes: list[Outcome]) -> str:
    """The markdown table of every figure, by section, then the outcomes per test file."""
    rows: dict[str, list[tuple[str, str]]] = {title: [] for title in DISPLAY}
    for name, figure in figures:
        rows[section_of(name)].append((name, figure))
    not_faults = {Path(f).name for f in NOT_FAULT_FILES}
    fault_tests = [o for o in outcomes if o.file.startswith("test_") and o.file not in not_faults]
    if fault_tests:
        survived = sum(o.status == "passed" for o in fault_tests)
        rows["Faults survived"].insert(
            0, ("fault, serial and two-host tests passed", f"{survived}/{len(fault_tests)}")
        )
    lines = ["| | figure | measured |", "|---|---|---|"]
    for title in DISPLAY:
        for i, (name, figure) in enumerate(rows[title]):
            lines.append(f"| {f'**{title}**' if i == 0 else ''} | {name} | {figure} |")
    by_file: dict[str, list[Outcome]] = {}
    for o in outcomes:
        by_file.setdefault(o.file, []).append(o)
    lines += ["", "| test file | passed | failed | skipped | s |", "|---|---|---|---|---|"]
    for file, tests in by_file.items():
        count = {s: sum(o.status == s for o in tests) for s in ("passed", "failed", "skipped")}
        seconds = sum(o.seconds for o in tests)
        lines.append(
            f"| {file} | {count['passed']} | {count['failed']} | {count['skipped']} | "
            f"{seconds:.0f} |"
        )
    return "\n".join(lines)


REPEAT_SELECTION = "tracks_as_on_one_host or five_percent or outage"
RATIO = re.compile(r"ratio ([0-9.]+)")


def repeat_two_hosts(runs: int, pytest_args: list[str], timeout_s: float) -> int:
    """Run the two-host tests ``runs`` times; print every run's figures; 1 if one failed."""
    test = str(INTEGRATION.relative_to(REPO) / "test_two_hosts.py")
    select = pytest_args or ["-k", REPEAT_SELECTION]
    rows: list[str] = []
    failures = 0
    for run in range(1, runs + 1):
        with tempfile.TemporaryDirectory(prefix="mecanum_two_hosts_") as tmp:
            log, junit = Path(tmp) / "figures.log", Path(tmp) / "junit.xml"
            # The ratio targets, not only the default run's guarantees.
            env = {
                **os.environ,
                "MECANUM_RELIABILITY_LOG": str(log),
                "MECANUM_LINK_TARGETS": "issue",
            }
            command = [
                sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider",
                "-p", "no:randomly", f"--junitxml={junit}", f"--basetemp={tmp}/t", test, *select,
            ]  # fmt: skip
            started = time.monotonic()
            try:
                done = subprocess.run(
                    command, cwd=REPO, env=env, capture_output=True, text=True,
                    timeout=timeout_s, check=False,
                )  # fmt: skip
                returncode, output = done.returncode, done.stdout + done.stderr
            except subprocess.TimeoutExpired as err:
                returncode, output = -1, str(err.stdout or "") + str(err.stderr or "")
            wall_s = time.monotonic() - started
            figures = read_figures(log)
            outcomes = read_outcomes(junit)
        failed = [o.name for o in outcomes if o.status == "failed"]
        ok = returncode == 0 and not failed and outcomes
        failures += not ok
        print(
            f"run {run}/{runs}: {'passed' if ok else 'FAILED'} "
            f"({sum(o.status == 'passed' for o in outcomes)} passed, {len(failed)} failed, "
            f"{wall_s:.0f} s)",
            flush=True,
        )
        for name in failed:
            print(f"  FAILED {name}")
        if not ok and not failed:
            print(output[-3000:])
        for name, figure in figures:
            print(f"  {name}: {figure}")
        ratios = {
            name.replace(", mean error", "").replace(" mean error", ""): m.group(1)
            for name, figure in figures
            if "mean error" in name and (m := RATIO.search(figure))
        }
        rows.append(
            f"| {run} | {'passed' if ok else 'FAILED'} | "
            + "; ".join(f"{k} {v}" for k, v in ratios.items())
            + f" | {wall_s:.0f} |"
        )
        sys.stdout.flush()
    print("\n| run | outcome | mean error / one-host mean | s |\n|---|---|---|---|")
    print("\n".join(rows))
    print(f"{runs - failures}/{runs} runs passed")
    return 1 if failures else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0] if __doc__ else None,
        epilog="Extra arguments after -- go to pytest (e.g. -- -k load).",
    )
    parser.add_argument(
        "--quick", action="store_true", help="short load (10 s), soak (1 min) and fuzzing (5 s)"
    )
    parser.add_argument(
        "--timeout", type=float, default=3600.0, help="bound on the whole pytest run, s (3600)"
    )
    parser.add_argument(
        "--repeat",
        type=int,
        metavar="N",
        help="run the two-host tests N times in a row instead, printing each run's figures",
    )
    parser.add_argument("pytest_args", nargs="*", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.repeat is not None:
        if args.repeat < 1:
            parser.error(f"--repeat must be at least 1, not {args.repeat}")
        return repeat_two_hosts(args.repeat, args.pytest_args, args.timeout)
    paths = reliability_paths()
    with tempfile.TemporaryDirectory(prefix="mecanum_reliability_") as tmp:
        log, junit = Path(tmp) / "figures.log", Path(tmp) / "junit.xml"
        env = {**os.environ, "MECANUM_RELIABILITY_LOG": str(log)}
        if args.quick:
            env.update(QUICK_ENV)
        command = [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-s",
            "-p",
            "no:cacheprovider",
            f"--junitxml={junit}",
            *paths,
            *args.pytest_args,
        ]
        print("running: " + " ".join(command[1:]), file=sys.stderr, flush=True)
        started = time.monotonic()
        try:
            done = subprocess.run(
                command,
                cwd=REPO,
                env=env,
                capture_output=True,
                text=True,
                timeout=args.timeout,
                check=False,
            )
            output, returncode = done.stdout + done.stderr, done.returncode
        except subprocess.TimeoutExpired as err:
            output = str(err.stdout or "") + str(err.stderr or "")
            returncode = -1
        wall_s = time.monotonic() - started
        figures = read_figures(log)
        outcomes = read_outcomes(junit)
    fuzz = re.search(r"fuzz_parser: (\d+) inputs in (\d+) s", output)
    if fuzz:
        inputs, seconds = fuzz.groups()
        figures.append(("firmware parser inputs fuzzed (libFuzzer)", f"{inputs} in {seconds} s"))
    failed = [f"{o.file}::{o.name}" for o in outcomes if o.status == "failed"]
    if returncode != 0 and not failed:
        print(output[-4000:], file=sys.stderr)
    lost = messages_lost(figures)
    print(format_table(figures, outcomes))
    summary_line = (
        f"{sum(o.status == 'passed' for o in outcomes)} passed, {len(failed)} failed, "
        f"{sum(o.status == 'skipped' for o in outcomes)} skipped in {wall_s:.0f} s"
        f"{' (quick)' if args.quick else ''}; messages lost: {lost}"
    )
    print(summary_line)
    for name in failed:
        print(f"FAILED {name}")
    print(
        json.dumps(
            {
                "quick": args.quick,
                "pytest_exit": returncode,
                "passed": sum(o.status == "passed" for o in outcomes),
                "failed": failed,
                "skipped": [f"{o.file}::{o.name}" for o in outcomes if o.status == "skipped"],
                "messages_lost": lost,
                "wall_s": round(wall_s, 1),
                "figures": dict(figures),
            }
        )
    )
    return 0 if returncode == 0 and not lost else 1


if __name__ == "__main__":
    sys.exit(main())
