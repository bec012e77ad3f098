"""mecanum-analyze: the NEES of /odom's covariance against the true pose
(mecanum_bringup.analysis.consistency), per run in summary.json and as a time series."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers.bags import ODOM, circle, odom_msg, write_bag

from mecanum_bringup.analysis import analyze_bag, write_outputs
from mecanum_bringup.bagio import decode_odometry, open_bag, read_raw

T0_NS = 20 * 1_000_000_000
ERROR = (0.01, -0.02, 0.03)  # x, y, yaw error of /odom against the truth


def _bag(path: Path, *, variances: tuple[float, float, float], with_truth: bool = True) -> Path:
    cov = np.zeros((6, 6))
    cov[0, 0], cov[1, 1], cov[5, 5] = variances
    cov[2, 2] = cov[3, 3] = cov[4, 4] = 1e-9
    msgs = []
    for i in range(201):
        t = i / 20
        t_ns = T0_NS + round(t * 1e9)
        x, y, yaw = circle(t)
        msgs.append(("/trajectory/reference", ODOM, t_ns, odom_msg(t_ns, x, y, yaw)))
        if with_truth:
            msgs.append(("/ground_truth/odom", ODOM, t_ns, odom_msg(t_ns, x, y, yaw)))
        ex, ey, eyaw = ERROR
        odom = odom_msg(t_ns, x + ex, y + ey, yaw + eyaw, pose_covariance=cov.reshape(36))
        msgs.append(("/odom", ODOM, t_ns, odom))
    return write_bag(path, msgs)


def test_the_pose_covariance_is_decoded_with_the_pose(tmp_path: Path) -> None:
    bag = _bag(tmp_path / "bag", variances=(1e-4, 4e-4, 9e-4))
    with open_bag(bag) as reader:
        odom = decode_odometry(read_raw(reader, "/odom"))
    np.testing.assert_allclose(odom.planar_pose_covariance[7], np.diag([1e-4, 4e-4, 9e-4]))


@pytest.mark.parametrize(
    ("variances", "nees"), [((1e-4, 4e-4, 9e-4), 3.0), ((1e-4, 1e-4, 1e-4), 14.0)]
)
def test_nees_per_run_and_as_a_time_series(
    tmp_path: Path, variances: tuple[float, float, float], nees: float
) -> None:
    result = analyze_bag(_bag(tmp_path / "bag", variances=variances))
    # (0.01^2 + 0.02^2 + 0.03^2) / the variances.
    np.testing.assert_allclose(result.odom_nees, nees, rtol=1e-6)
    assert result.odom_nees.size == 201
    outputs = write_outputs(result, tmp_path / "out", figures=False)
    summary = json.loads(outputs.summary.read_text())
    assert summary["odom_nees_mean"] == pytest.approx(nees, rel=1e-6)
    assert summary["odom_nees_dof"] == 3
    series = np.loadtxt(tmp_path / "out" / "odom_nees.csv", delimiter=",", skiprows=1)
    assert series.shape == (201, 2)
    assert series[0, 0] == pytest.approx(0.0) and series[-1, 0] == pytest.approx(10.0)


def test_without_the_true_pose_there_is_no_nees(tmp_path: Path) -> None:
    result = analyze_bag(_bag(tmp_path / "bag", variances=(1e-4, 1e-4, 1e-4), with_truth=False))
    summary = result.summary()
    assert summary["odom_nees_mean"] is None and summary["odom_nees_dof"] is None
    assert not (tmp_path / "out" / "odom_nees.csv").exists()
