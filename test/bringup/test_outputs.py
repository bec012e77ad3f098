"""write_outputs: summary.json, aligned.csv, TUM files and figures (analysis.outputs)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers.bags import (
    ODOM,
    circle,
    odom_msg,
    status_msg,
    twist_msg,
    twist_stamped_msg,
    write_bag,
)

from mecanum_bringup.analyze import analyze_bag, write_outputs

T0_NS = 50 * 1_000_000_000
REQUIRED_KEYS = {
    "trajectory",
    "heading",
    "odom_source",
    "sim_duration_s",
    "wall_duration_s",
    "mean_error_m",
    "max_error_m",
    "rmse_m",
    "cross_track_mean_m",
    "bag",
}


def _run_bag(
    path: Path,
    *,
    seconds: float = 20.0,
    offset=lambda t: (0.01, 0.0),
    actual_topic: str = "/ground_truth/odom",
    actual_rate_hz: float = 200.0,
    actual_shift_s: float = 0.0,
    lap_s: float | None = None,
    laps: int | None = None,
    stamped_cmd: bool = False,
    storage: str = "mcap",
) -> Path:
    """A circle at 50 Hz on the reference; the actual pose = reference + offset(t), at its rate."""
    msgs = []
    for i in range(int(seconds * 50) + 1):
        t = i / 50
        x, y, yaw = circle(t)
        t_ns = T0_NS + round(t * 1e9)
        msgs.append(
            ("/trajectory/reference", ODOM, t_ns, odom_msg(t_ns, x, y, yaw, v=(0.6, 0, 0.6)))
        )
        cmd_type = "geometry_msgs/msg/TwistStamped" if stamped_cmd else "geometry_msgs/msg/Twist"
        cmd = twist_stamped_msg(t_ns, 0.5, 0.1, 0.6) if stamped_cmd else twist_msg(0.5, 0.1, 0.6)
        msgs.append(("/cmd_vel", cmd_type, t_ns, cmd))
        if i % 25 == 0:
            status = {"state": "running", "t_s": t, "trajectory": "circle", "heading": "tangent"}
            if lap_s is not None:
                status.update(lap_duration_s=lap_s, laps=laps, lap=int(t // lap_s) + 1)
            msgs.append(("/trajectory/status", "std_msgs/msg/String", t_ns, status_msg(**status)))
    for i in range(int(seconds * actual_rate_hz) + 1):
        t = i / actual_rate_hz + actual_shift_s
        x, y, yaw = circle(t)
        dx, dy = offset(t)
        t_ns = T0_NS + round(t * 1e9)
        msgs.append(
            (actual_topic, ODOM, t_ns, odom_msg(t_ns, x + dx, y + dy, yaw, v=(0.61, 0, 0.6)))
        )
    msgs.sort(key=lambda m: m[2])
    return write_bag(path, msgs, storage=storage)


def test_outputs_summary_csv_tum_and_figures(tmp_path):
    bag = _run_bag(tmp_path / "bag", lap_s=10.0, laps=2)
    result = analyze_bag(bag)
    out = write_outputs(result, tmp_path / "out", summary_extra={"wall_duration_s": 1.5})
    summary = json.loads(out.summary.read_text())
    assert summary.keys() >= REQUIRED_KEYS
    assert summary["wall_duration_s"] == 1.5
    assert summary["bag"] == str(bag)
    assert summary["mean_error_m"] == pytest.approx(result.errors.mean_m)
    assert len(summary["laps"]) == 2
    rows = np.loadtxt(out.aligned_csv, delimiter=",", skiprows=1)
    assert rows.shape == (len(result.t_s), 10)
    np.testing.assert_allclose(rows[:, 7], result.error_m, rtol=1e-8)
    # evo (the bench extra) reads them as an independent check of the TUM format.
    file_interface = pytest.importorskip("evo.tools.file_interface", reason="pip install evo")
    ref = file_interface.read_tum_trajectory_file(str(out.reference_tum))
    act = file_interface.read_tum_trajectory_file(str(out.actual_tum))
    assert ref.num_poses == 1001 and act.num_poses == 4001
    assert ref.timestamps[0] == pytest.approx(T0_NS * 1e-9)
    for name in ("xy", "velocity", "error"):
        png = out.figures[name]
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
