"""``mecanum-bringup sweep`` end to end on real Ray: local, failing and hanging runs, resume after
Ctrl-C, and a two-node cluster. Every run is a real lockstep simulation of the whole graph."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")
ray = pytest.importorskip("ray", reason="needs Ray: pip install -e '.[sweep]'")

from ray.cluster_utils import Cluster  # noqa: E402

from mecanum_bringup.run_plan import OdomSource, SimRunOptions  # noqa: E402
from mecanum_bringup.runner import run_sim  # noqa: E402

pytestmark = pytest.mark.slow

BIN = Path(sys.executable).with_name("mecanum-bringup")
# A small circle: a run is a few seconds of wall time.
SMALL = [
    "--set",
    "trajectory_tracker.circle_radius=0.15",
    "--set",
    "trajectory_tracker.ramp_time=0.5",
]
REQUIRED = ["mean_error_m", "max_error_m", "rmse_m", "cross_track_mean_m", "sim_duration_s",
            "wall_duration_s", "status", "failure_reason"]  # fmt: skip


def sweep(*args: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(BIN), "sweep", *args], capture_output=True, text=True, timeout=timeout, check=False
    )


def rows_of(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open() as f:
        return list(csv.DictReader(f))


def test_small_sweep_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    done = sweep("--trajectory", "circle", "--heading", "fixed", "tangent", "--odom",
                 "ground-truth", "wheel", *SMALL, "--workers", "2", "--out", str(out))  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    rows = rows_of(out)
    assert len(rows) == 4
    assert set(REQUIRED) <= set(rows[0])
    assert {(r["heading"], r["odom"]) for r in rows} == {
        ("fixed", "ground-truth"), ("fixed", "wheel"), ("tangent", "ground-truth"),
        ("tangent", "wheel"),
    }  # fmt: skip
    for r in rows:
        assert r["status"] == "ok", r
        assert 0 < float(r["mean_error_m"]) < 0.005  # each robot really followed its circle
        assert float(r["sim_duration_s"]) > 5
        assert 1 <= int(r["ros_domain"]) <= 101  # a leased domain of its own
        run_dir = Path(r["out_dir"])
        summary = json.loads((run_dir / "summary.json").read_text())  # the sim run's own files
        assert summary["mean_error_m"] == float(r["mean_error_m"])
        assert (run_dir / "bag").is_dir()
        assert (run_dir / "xy.png").is_file()
    info = json.loads((out / "sweep.json").read_text())
    assert info["engine"] == "ray"
    assert info["ray_version"] == ray.__version__
    assert (info["workers"], info["runs"], info["failed"]) == (2, 4, 0)
    assert info["wall_s"] > 0
    # Parquet holds the same table.
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(out / "results.parquet").to_pylist()
    assert [t["run_id"] for t in table] == [r["run_id"] for r in rows]
    # The summary is grouped by the swept parameters; the figures exist.
    assert "heading  odom" in done.stdout
    assert (out / "summary.txt").read_text().count("\n") == 2 + 4
    assert (out / "figures" / "error_vs_heading.png").stat().st_size > 1000
    assert (out / "figures" / "error_vs_odom.png").stat().st_size > 1000
    # A sweep run is exactly a `mecanum-bringup sim` run: lockstep gives the same errors.
    wheel_fixed = next(r for r in rows if (r["heading"], r["odom"]) == ("fixed", "wheel"))
    small = {"trajectory_tracker": {"circle_radius": 0.15, "ramp_time": 0.5}}
    direct = run_sim(
        SimRunOptions(trajectory="circle", odom=OdomSource.WHEEL, node_overrides=small),
        tmp_path / "direct",
        show_progress=False,
        figures=False,
    )
    assert direct.analysis is not None
    assert direct.analysis.errors.mean_m == float(wheel_fixed["mean_error_m"])


def test_failing_and_hanging_runs_are_recorded_and_the_sweep_completes(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n0.0,0.0\n")  # one waypoint: no trajectory
    spec = tmp_path / "sweep.yaml"
    spec.write_text(
        "grid:\n"
        "  - {trajectory: circle}\n"
        f"  - {{trajectory: {bad}}}\n"
        "  - {trajectory: circle, laps: 400}\n"  # far longer than the time-out: hangs
        "timeout_s: 20\n"
    )
    out = tmp_path / "sw"
    start = time.monotonic()
    done = sweep(str(spec), *SMALL, "--workers", "2", "--out", str(out), "--no-figures")
    assert done.returncode == 1, done.stderr[-3000:]  # some runs failed
    rows = {(r["trajectory"], r["laps"]): r for r in rows_of(out)}
    assert len(rows) == 3
    assert rows[("circle", "")]["status"] == "ok"
    failed = rows[(str(bad), "")]
    assert failed["status"] == "failed"
    assert failed["attempts"] == "2"  # retried once
    assert "need at least 2 waypoints" in failed["failure_reason"]
    assert str(bad) in failed["failure_reason"]
    hung = rows[("circle", "400")]
    assert hung["status"] == "failed"
    assert hung["attempts"] == "2"
    assert hung["failure_reason"].count("timed out after 20 s") == 2
    info = json.loads((out / "sweep.json").read_text())
    assert (info["runs"], info["failed"], info["ok"]) == (3, 2, 1)
    assert time.monotonic() - start < 240
    assert "FAILED" in done.stderr


def test_interrupted_sweep_resumes_where_it_stopped(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    args = ["--trajectory", "circle", "--laps", "1-3", *SMALL, "--workers", "1",
            "--out", str(out), "--no-figures", "--no-bags"]  # fmt: skip
    proc = subprocess.Popen(
        [str(BIN), "sweep", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    journal = out / "results.jsonl"
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and proc.poll() is None:
        if journal.exists() and journal.read_text().count("\n") >= 1:
            break
        time.sleep(0.2)
    assert proc.poll() is None, "the sweep ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)  # Ctrl-C
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err[-3000:]
    first = [json.loads(line) for line in journal.read_text().splitlines()]
    assert 1 <= len(first) < 3
    assert json.loads((out / "sweep.json").read_text())["interrupted"] is True
    again = sweep(*args)
    assert again.returncode == 0, again.stderr[-3000:]
    assert f"{len(first)} done before" in again.stdout
    lines = [json.loads(line) for line in journal.read_text().splitlines()]
    assert len(lines) == 3  # the done runs were not run again
    assert lines[: len(first)] == first
    rows = rows_of(out)
    assert [r["laps"] for r in rows] == ["1", "2", "3"]
    assert all(r["status"] == "ok" for r in rows)
    assert not any(Path(r["out_dir"], "bag").exists() for r in rows)  # --no-bags
    assert all(Path(r["out_dir"], "summary.json").exists() for r in rows)
    info = json.loads((out / "sweep.json").read_text())
    assert (info["skipped"], info["ran_now"], info["interrupted"]) == (
        len(first),
        3 - len(first),
        False,
    )


def test_two_node_cluster_spreads_the_runs(tmp_path: Path) -> None:
    store = 100 * 1024 * 1024
    cluster = Cluster(
        initialize_head=True, head_node_args={"num_cpus": 1, "object_store_memory": store}
    )
    try:
        cluster.add_node(num_cpus=1, object_store_memory=store)
        cluster.wait_for_nodes()
        out = tmp_path / "sw"
        done = sweep("--trajectory", "circle", "--heading", "fixed", "tangent", *SMALL,
                     "--address", cluster.address, "--out", str(out), "--no-figures")  # fmt: skip
        assert done.returncode == 0, done.stderr[-3000:]
        rows = rows_of(out)
        assert [r["status"] for r in rows] == ["ok", "ok"]
        info = json.loads((out / "sweep.json").read_text())
        assert info["workers"] == 2  # the cluster's CPUs
        assert info["address"] == cluster.address
        assert len({r["node_id"] for r in rows}) == 2  # one run on each node
        assert set(info["nodes"]) == {r["node_id"] for r in rows}
    finally:
        cluster.shutdown()
        os.environ.pop("RAY_ADDRESS", None)
