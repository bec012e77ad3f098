"""Tracking error metrics: how far the robot strayed from its reference (pure numpy).

Definitions (the thesis's and evo's):

* position error: Euclidean distance between the actual and the desired position *at the same
  time*, per sample, m (the thesis's "error"; evo's APE translation part);
* its ``mean``, ``max``, ``min``, ``median``, ``rmse`` = sqrt(mean(e^2)), and ``std`` = the
  population standard deviation (numpy's default ``ddof=0``, as evo uses);
* cross-track error: distance from each actual position to the reference *path* (a polyline),
  regardless of timing, m; exact distance to the nearest segment;
* heading error: ``wrap(actual_yaw - desired_yaw)`` in [-pi, pi), rad; statistics of its absolute
  value.

:func:`tracking_errors` is vectorised and exact; 360 000 samples against a path of a few thousand
segments take about a second (segments are pruned per chunk of samples with bounding circles
before the exact distances are computed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_kinematics.frames import wrap_angle

FloatArray = NDArray[np.float64]

_CHUNK = 256  # samples per chunk of the cross-track search (measured fastest)
_BLOCK = 64  # path segments per bounding circle
_NEAREST = 8  # nearest vertices whose segments are measured first
_CHUNK_KD = 4096  # points per chunk of the segment distances (fits the cache)


@dataclass(frozen=True)
class TrackingErrors:
    """Error statistics of one run; all distances in m, angles in rad.

    Attributes:
        t_s: Sample times, shape (N,), s.
        position_error_m: Distance to the desired position at the same time, shape (N,).
        cross_track_error_m: Distance to the reference path, shape (N,).
        heading_error_rad: ``wrap(actual_yaw - desired_yaw)``, shape (N,).
        mean_m: Mean position error.
        max_m: Largest position error.
        min_m: Smallest position error.
        median_m: Median position error.
        rmse_m: Root mean square position error.
        std_m: Population standard deviation of the position error.
        cross_track_mean_m: Mean cross-track error.
        cross_track_max_m: Largest cross-track error.
        cross_track_rmse_m: RMS cross-track error.
        heading_mean_rad: Mean |heading error|.
        heading_max_rad: Largest |heading error|.
        heading_rmse_rad: RMS heading error.
    """

    t_s: FloatArray
    position_error_m: FloatArray
    cross_track_error_m: FloatArray
    heading_error_rad: FloatArray
    mean_m: float
    max_m: float
    min_m: float
    median_m: float
    rmse_m: float
    std_m: float
    cross_track_mean_m: float
    cross_track_max_m: float
    cross_track_rmse_m: float
    heading_mean_rad: float
    heading_max_rad: float
    heading_rmse_rad: float

    @classmethod
    def from_samples(
        cls,
        t_s: FloatArray,
        position_error_m: FloatArray,
        cross_track_error_m: FloatArray,
        heading_error_rad: FloatArray,
    ) -> TrackingErrors:
        """The statistics of per-sample errors (all arrays shape (N,), N >= 1)."""
        position, cross, heading = position_error_m, cross_track_error_m, heading_error_rad
        abs_heading = np.abs(heading)
        return cls(
            t_s=t_s,
            position_error_m=position,
            cross_track_error_m=cross,
            heading_error_rad=heading,
            mean_m=float(np.mean(position)),
            max_m=float(np.max(position)),
            min_m=float(np.min(position)),
            median_m=float(np.median(position)),
            rmse_m=float(np.sqrt(np.mean(position**2))),
            std_m=float(np.std(position)),
            cross_track_mean_m=float(np.mean(cross)),
            cross_track_max_m=float(np.max(cross)),
            cross_track_rmse_m=float(np.sqrt(np.mean(cross**2))),
            heading_mean_rad=float(np.mean(abs_heading)),
            heading_max_rad=float(np.max(abs_heading)),
            heading_rmse_rad=float(np.sqrt(np.mean(heading**2))),
        )

    def subset(self, rows: NDArray[np.intp] | NDArray[np.int64]) -> TrackingErrors:
        """The statistics of some of the samples (e.g. one lap), without recomputing them."""
        return TrackingErrors.from_samples(
            self.t_s[rows],
            self.position_error_m[rows],
            self.cross_track_error_m[rows],
            self.heading_error_rad[rows],
        )

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.t_s.shape[0])

    def summary(self) -> dict[str, float]:
        """The scalar statistics by name (for logs, JSON, tables)."""
        names = (
            "mean_m", "max_m", "min_m", "median_m", "rmse_m", "std_m", "cross_track_mean_m",
            "cross_track_max_m", "cross_track_rmse_m", "heading_mean_rad", "heading_max_rad",
            "heading_rmse_rad",
        )  # fmt: skip
        return {name: float(getattr(self, name)) for name in names}


def tracking_errors(
    t_s: ArrayLike,
    actual_xyyaw: ArrayLike,
    reference_xyyaw: ArrayLike,
    *,
    reference_path: ArrayLike | None = None,
) -> TrackingErrors:
    """Errors between time-aligned actual and reference poses.

    Args:
        t_s: Sample times, shape (N,), s.
        actual_xyyaw: Actual poses ``(x, y, yaw)``, shape (N, 3), m and rad.
        reference_xyyaw: Desired poses at the same times, shape (N, 3).
        reference_path: The reference path for the cross-track error as a polyline, shape
            (M, 2) or (M, 3) (only x, y are used), M >= 2; sample it densely (e.g. 100 Hz).
            None: the reference positions themselves.

    Returns:
        Per-sample errors and their statistics.

    Raises:
        ValueError: Shapes disagree, N < 1, a path of fewer than 2 points, or non-finite values.
    """
    t = np.asarray(t_s, dtype=np.float64).reshape(-1)
    actual = np.asarray(actual_xyyaw, dtype=np.float64)
    reference = np.asarray(reference_xyyaw, dtype=np.float64)
    n = t.shape[0]
    for name, array in (("actual_xyyaw", actual), ("reference_xyyaw", reference)):
        if array.shape != (n, 3):
            msg = f"{name} must have shape ({n}, 3) to match t_s, got {array.shape}"
            raise ValueError(msg)
    if n < 1:
        msg = "tracking_errors needs at least one sample"
        raise ValueError(msg)
    if not (np.all(np.isfinite(actual)) and np.all(np.isfinite(reference))):
        msg = "tracking_errors: poses must be finite"
        raise ValueError(msg)
    path = reference[:, :2] if reference_path is None else np.asarray(reference_path, float)
    if path.ndim != 2 or path.shape[1] not in (2, 3) or path.shape[0] < 1:
        msg = f"reference_path must have shape (M, 2) or (M, 3), got {path.shape}"
        raise ValueError(msg)
    if not np.all(np.isfinite(path)):
        msg = "reference_path must be finite"
        raise ValueError(msg)

    position = np.hypot(actual[:, 0] - reference[:, 0], actual[:, 1] - reference[:, 1])
    cross = distance_to_polyline(actual[:, :2], path[:, :2])
    heading = wrap_angle(actual[:, 2] - reference[:, 2])
    return TrackingErrors.from_samples(t, position, cross, heading)


def distance_to_polyline(points_xy: ArrayLike, polyline_xy: ArrayLike) -> FloatArray:
    """Exact distance from each point to the nearest segment of a polyline.

    With scipy, a k-d tree of the vertices gives each point its nearest vertices; the segments
    next to them are measured, which is exact whenever the k-th nearest vertex is farther than
    (distance found) + (longest segment) / 2: the nearest segment has a point within the distance
    found, so one of its ends lies within that bound. The points where it is not proven (or
    without scipy) take the block search of :func:`_distance_by_blocks`.

    Args:
        points_xy: Points, shape (N, 2), m.
        polyline_xy: Polyline vertices, shape (M, 2), M >= 1 (one vertex: distance to it).

    Returns:
        Distances, shape (N,), m.
    """
    points = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    vertices = np.asarray(polyline_xy, dtype=np.float64).reshape(-1, 2)
    if vertices.shape[0] < 2 * _NEAREST or points.shape[0] < 1000:
        return _distance_by_blocks(points, vertices)
    try:
        from scipy.spatial import cKDTree  # noqa: PLC0415 (optional, slow import)
    except ImportError:
        return _distance_by_blocks(points, vertices)
    deltas = vertices[1:] - vertices[:-1]
    half_longest = 0.5 * float(np.sqrt(np.max(np.sum(deltas * deltas, axis=1))))
    tree = cKDTree(vertices)
    m = vertices.shape[0] - 1  # segments; segment j joins vertices j and j + 1
    out = np.empty(points.shape[0])
    todo = np.arange(points.shape[0])
    for k in (_NEAREST, 4 * _NEAREST):  # most points are proven with few neighbours
        kth_distance, nearest = tree.query(points[todo], k=min(k, vertices.shape[0]))
        segments = np.concatenate(
            [np.clip(nearest - 1, 0, m - 1), np.clip(nearest, 0, m - 1)], axis=1
        )
        found = _segment_distance(points[todo], vertices, segments)
        proven = kth_distance[:, -1] > found + half_longest
        out[todo[proven]] = found[proven]
        todo = todo[~proven]
        if not todo.size:
            return out
    out[todo] = _distance_by_blocks(points[todo], vertices)
    return out


def _segment_distance(
    points: FloatArray, vertices: FloatArray, segments: NDArray[np.intp]
) -> FloatArray:
    """Least distance from each point (N, 2) to its candidate segments (indices (N, K)), (N,).

    Done in chunks of points that stay in the cache, on x and y separately.
    """
    out = np.empty(points.shape[0])
    sx, sy = vertices[:-1, 0], vertices[:-1, 1]
    dx, dy = vertices[1:, 0] - sx, vertices[1:, 1] - sy
    l2 = dx * dx + dy * dy
    for lo in range(0, points.shape[0], _CHUNK_KD):
        seg = segments[lo : lo + _CHUNK_KD]
        rx = points[lo : lo + _CHUNK_KD, 0, None] - sx[seg]
        ry = points[lo : lo + _CHUNK_KD, 1, None] - sy[seg]
        ddx, ddy = dx[seg], dy[seg]
        with np.errstate(invalid="ignore", divide="ignore"):
            u = (rx * ddx + ry * ddy) / l2[seg]
        u = np.clip(np.nan_to_num(u, nan=0.0), 0.0, 1.0)  # zero-length segment: its start
        # The same arithmetic as the block search, so both give the same bits.
        out[lo : lo + _CHUNK_KD] = np.sqrt(
            np.min((rx - u * ddx) ** 2 + (ry - u * ddy) ** 2, axis=1)
        )
    return out


def _distance_by_blocks(points: FloatArray, vertices: FloatArray) -> FloatArray:
    """:func:`distance_to_polyline` by a block search, no scipy.

    Chunks of points are tested against bounding circles of blocks of segments first; only the
    blocks that may hold a chunk's nearest segment are searched exactly, so the cost stays close
    to linear in the number of points for time-ordered samples. Shapes as there.
    """
    if vertices.shape[0] == 1:
        return np.asarray(np.hypot(*(points - vertices[0]).T), dtype=np.float64)
    starts = vertices[:-1]
    deltas = vertices[1:] - vertices[:-1]
    lengths2 = np.sum(deltas * deltas, axis=1)
    m = starts.shape[0]
    n_blocks = -(-m // _BLOCK)
    # Bounding circle of each block of segments: centre = mean of its vertices, radius = the
    # farthest vertex (segments are convex hulls of their vertices, so this bounds them).
    centres = np.empty((n_blocks, 2))
    radii = np.empty(n_blocks)
    for b in range(n_blocks):
        block = vertices[b * _BLOCK : min(m, (b + 1) * _BLOCK) + 1]
        centres[b] = block.mean(axis=0)
        radii[b] = np.max(np.hypot(*(block - centres[b]).T))
    out = np.empty(points.shape[0])
    for lo in range(0, points.shape[0], _CHUNK):
        chunk = points[lo : lo + _CHUNK]
        to_centre = np.hypot(
            chunk[:, None, 0] - centres[None, :, 0], chunk[:, None, 1] - centres[None, :, 1]
        )
        upper = np.min(to_centre + radii[None, :], axis=1)  # some segment is at most this far
        lower = np.maximum(to_centre - radii[None, :], 0.0)  # no segment of a block is nearer
        needed = np.flatnonzero(np.any(lower <= upper[:, None], axis=0))
        index = np.concatenate([np.arange(b * _BLOCK, min(m, (b + 1) * _BLOCK)) for b in needed])
        s, d, l2 = starts[index], deltas[index], lengths2[index]
        rel_x = chunk[:, None, 0] - s[None, :, 0]
        rel_y = chunk[:, None, 1] - s[None, :, 1]
        with np.errstate(invalid="ignore", divide="ignore"):
            u = (rel_x * d[None, :, 0] + rel_y * d[None, :, 1]) / l2[None, :]
        u = np.clip(np.nan_to_num(u, nan=0.0), 0.0, 1.0)  # zero-length segment: its start
        dist2 = (rel_x - u * d[None, :, 0]) ** 2 + (rel_y - u * d[None, :, 1]) ** 2
        out[lo : lo + _CHUNK] = np.sqrt(np.min(dist2, axis=1))
    return out
