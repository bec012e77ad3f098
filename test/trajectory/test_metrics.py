"""Error metrics: the thesis's/evo's definitions, exact cross-track distance, speed."""

from __future__ import annotations

import time

import numpy as np
import pytest

from mecanum_trajectory.metrics import distance_to_polyline, tracking_errors
from mecanum_trajectory.trajectories import make_trajectory


def test_statistics_match_the_definitions():
    t = np.arange(4.0)
    reference = np.zeros((4, 3))
    actual = np.array([[0.0, 0.0, 0.0], [0.3, 0.4, 0.1], [0.0, 1.0, -0.2], [2.0, 0.0, 3.0]])
    e = tracking_errors(t, actual, reference)
    np.testing.assert_allclose(e.position_error_m, [0.0, 0.5, 1.0, 2.0])
    assert e.mean_m == pytest.approx(0.875)
    assert e.max_m == pytest.approx(2.0)
    assert e.min_m == 0.0
    assert e.median_m == pytest.approx(0.75)
    assert e.rmse_m == pytest.approx(np.sqrt((0.25 + 1 + 4) / 4))
    assert e.std_m == pytest.approx(np.std([0.0, 0.5, 1.0, 2.0]))  # population std (ddof=0)
    assert e.heading_max_rad == pytest.approx(3.0)
    assert e.summary()["mean_m"] == e.mean_m


def test_heading_error_wraps():
    t = np.array([0.0])
    e = tracking_errors(t, [[0, 0, np.pi - 0.1]], [[0, 0, -np.pi + 0.1]])
    assert e.heading_error_rad[0] == pytest.approx(-0.2)


def test_cross_track_ignores_timing():
    # The robot is exactly on the path but late: position error > 0, cross-track ~ 0.
    trajectory = make_trajectory("circle")
    t = np.linspace(1.0, 10.0, 50)
    late = trajectory.sample(t - 0.5).pose
    e = tracking_errors(
        t, late, trajectory.sample(t).pose, reference_path=trajectory.path(step_s=0.01).pose
    )
    assert e.mean_m > 0.05
    assert e.cross_track_max_m < 1e-4


def test_cross_track_equals_brute_force():
    rng = np.random.default_rng(1)
    path = make_trajectory("lemniscate").path(step_s=0.05).pose[:, :2]
    points = rng.uniform(-1.2, 1.2, (3000, 2))
    fast = distance_to_polyline(points, path)
    s, d = path[:-1], path[1:] - path[:-1]
    rel = points[:, None, :] - s[None]
    u = np.clip(np.sum(rel * d[None], axis=2) / np.sum(d * d, axis=1)[None], 0.0, 1.0)
    brute = np.sqrt(np.min(np.sum((rel - u[..., None] * d[None]) ** 2, axis=2), axis=1))
    np.testing.assert_allclose(fast, brute, atol=1e-12)


@pytest.mark.parametrize("noise_m", [0.003, 0.05, 0.5])
def test_kd_tree_search_gives_the_bits_of_the_block_search(noise_m):
    """Near the path (the usual case) and far from it (the proof fails, the fallback runs)."""
    from mecanum_trajectory.metrics import _distance_by_blocks  # noqa: PLC0415

    rng = np.random.default_rng(2)
    path = make_trajectory("lemniscate", laps=2).path(step_s=0.01).pose[:, :2]
    path[7] = path[6]  # a zero-length segment
    points = path[rng.integers(0, len(path), 20_000)] + rng.normal(0.0, noise_m, (20_000, 2))
    np.testing.assert_array_equal(
        distance_to_polyline(points, path), _distance_by_blocks(points, path)
    )


def test_shape_errors_are_clear():
    with pytest.raises(ValueError, match=r"actual_xyyaw must have shape \(2, 3\)"):
        tracking_errors([0, 1], np.zeros((3, 3)), np.zeros((2, 3)))


def test_360k_samples_in_seconds():
    trajectory = make_trajectory("lemniscate", laps=20)
    t = np.linspace(0.0, trajectory.duration_s, 360_000)
    reference = trajectory.sample(t).pose
    actual = reference + np.random.default_rng(0).normal(0.0, 0.003, reference.shape)
    started = time.perf_counter()
    e = tracking_errors(
        t, actual, reference, reference_path=make_trajectory("lemniscate").path(step_s=0.01).pose
    )
    elapsed = time.perf_counter() - started
    assert e.n_samples == 360_000
    assert e.cross_track_mean_m < e.mean_m
    assert elapsed < 20.0  # about 1-2 s on an idle core
