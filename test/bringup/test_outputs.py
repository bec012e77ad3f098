"""write_outputs: summary.json, aligned.csv, TUM files and figures (analysis.outputs)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers.bags import (
    SUMMARY_KEYS,
    T0_NS,
    circle_run_bag,
)

from mecanum_bringup.analyze import analyze_bag, write_outputs


def test_outputs_summary_csv_tum_and_figures(tmp_path):
    bag = circle_run_bag(tmp_path / "bag", lap_s=10.0, laps=2)
    result = analyze_bag(bag)
    out = write_outputs(result, tmp_path / "out", summary_extra={"wall_duration_s": 1.5})
    summary = json.loads(out.summary.read_text())
    assert summary.keys() >= SUMMARY_KEYS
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
