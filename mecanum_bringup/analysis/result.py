"""The analysis result types: what :func:`~mecanum_bringup.analysis.analyze_bag` returns.

Pure data (numpy arrays in frozen dataclasses) and the ``summary.json`` mapping. New metrics
extend :class:`BagAnalysis` with a field that has a default and :meth:`BagAnalysis.summary`
with its keys (``extra_metrics`` takes keys computed elsewhere without touching this module).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mecanum_description.interfaces import (
    CMD_VEL,
    GROUND_TRUTH_ODOM,
    ODOM,
    TRAJECTORY_REFERENCE,
    TRAJECTORY_STATUS,
)
from mecanum_kinematics.consistency import POSE_NEES_DOF as ODOM_NEES_DOF
from mecanum_trajectory.metrics import TrackingErrors

REFERENCE_TOPIC = TRAJECTORY_REFERENCE.absolute
ACTUAL_TOPICS = (GROUND_TRUTH_ODOM.absolute, ODOM.absolute)
STATUS_TOPIC = TRAJECTORY_STATUS.absolute
COMMAND_TOPIC = CMD_VEL.absolute

#: The thesis's Tables II-IV: mean and max position error of each trajectory, cm.
THESIS_ERRORS_CM: dict[str, tuple[float, float]] = {
    "lemniscate": (0.53427, 1.2019),
    "square": (2.5511, 4.5986),
    "circle": (0.57503, 1.6669),
}
THESIS_TABLES = {"lemniscate": "II", "square": "III", "circle": "IV"}


@dataclass(frozen=True)
class CommandSeries:
    """Commanded twists from ``/cmd_vel``.

    Attributes:
        t_s: Time of each command (header stamp if stamped and on the run's clock, else bag
            time), shape (M,), s, relative to the analysis time origin.
        twist: (vx, vy, wz) of each command, shape (M, 3), m/s and rad/s.
    """

    t_s: NDArray[np.float64]
    twist: NDArray[np.float64]


@dataclass(frozen=True)
class LapResult:
    """Errors of one lap.

    Attributes:
        lap: Lap number, from 1.
        start_s: Start of the lap, s (relative to the analysis time origin).
        end_s: End of the lap, s.
        samples: Aligned samples in the lap.
        errors: The metrics of the lap.
    """

    lap: int
    start_s: float
    end_s: float
    samples: int
    errors: TrackingErrors


@dataclass(frozen=True)
class BagAnalysis:
    """Everything :func:`analyze_bag` found in one bag.

    Times ``*_t_s`` are seconds relative to ``t0_s``, the first aligned reference stamp.

    Attributes:
        bag: The bag's path.
        reference_topic: Topic of the desired pose.
        actual_topic: Topic of the actual pose.
        trajectory: Trajectory name from ``/trajectory/status`` (None if absent).
        heading: Heading mode from ``/trajectory/status`` (None if absent).
        odom_source: Odometry the controller used, from the status (None if absent).
        t0_s: Absolute time of the first aligned sample, s.
        t_s: Aligned sample times, shape (N,), s.
        reference_xyyaw: Desired pose at each sample (yaw unwrapped), shape (N, 3).
        actual_xyyaw: Interpolated actual pose at each sample (yaw unwrapped), shape (N, 3).
        error_m: Position error at each sample, shape (N,), m.
        heading_error_rad: Heading error (actual - reference, wrapped), shape (N,), rad.
        lap_index: Lap of each sample, from 1, shape (N,).
        errors: Metrics of the whole run (a ``mecanum_trajectory.metrics.TrackingErrors``).
        laps: Metrics per lap.
        sim_duration_s: Span of the reference stamps, s.
        reference_twist_t_s: Times of the reference twists, shape (R,), s.
        reference_twist: Desired (vx, vy, wz), body frame, shape (R, 3).
        actual_twist_t_s: Times of the measured twists, shape (A,), s.
        actual_twist: Measured (vx, vy, wz), body frame, shape (A, 3).
        command: Commanded twists, or None when the bag has no ``/cmd_vel``.
        reference_tum: Full reference trajectory as TUM rows, shape (R, 8).
        actual_tum: Full actual trajectory as TUM rows, shape (A, 8).
        status: The last ``/trajectory/status`` JSON object (empty if none).
        warnings: One-line notes about the bag (e.g. it was not closed), for the user.
        extra_metrics: Further ``summary.json`` keys computed from the bag (extensions).
        odom_nees_t_s: Times of the NEES values of ``/odom`` against the true pose, s
            (relative to ``t0_s``), shape (K,); empty when the bag lacks either topic.
        odom_nees: NEES of each ``/odom`` message (x, y, yaw: 3 degrees of freedom), shape (K,).
    """

    bag: Path
    reference_topic: str
    actual_topic: str
    trajectory: str | None
    heading: str | None
    odom_source: str | None
    t0_s: float
    t_s: NDArray[np.float64]
    reference_xyyaw: NDArray[np.float64]
    actual_xyyaw: NDArray[np.float64]
    error_m: NDArray[np.float64]
    heading_error_rad: NDArray[np.float64]
    lap_index: NDArray[np.int64]
    errors: TrackingErrors
    laps: tuple[LapResult, ...]
    sim_duration_s: float
    reference_twist_t_s: NDArray[np.float64]
    reference_twist: NDArray[np.float64]
    actual_twist_t_s: NDArray[np.float64]
    actual_twist: NDArray[np.float64]
    command: CommandSeries | None
    reference_tum: NDArray[np.float64]
    actual_tum: NDArray[np.float64]
    status: Mapping[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    extra_metrics: Mapping[str, Any] = field(default_factory=dict)
    odom_nees_t_s: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    odom_nees: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def summary(self, **extra: Any) -> dict[str, Any]:
        """The ``summary.json`` content; ``extra`` keys (e.g. ``wall_duration_s``) win."""
        e = self.errors
        out: dict[str, Any] = {
            "bag": str(self.bag),
            "trajectory": self.trajectory,
            "heading": self.heading,
            "odom_source": self.odom_source,
            "reference_topic": self.reference_topic,
            "actual_topic": self.actual_topic,
            "sim_duration_s": self.sim_duration_s,
            "wall_duration_s": None,
            "samples": len(self.t_s),
            "mean_error_m": float(e.mean_m),
            "max_error_m": float(e.max_m),
            "rmse_m": float(e.rmse_m),
            "median_error_m": float(e.median_m),
            "std_error_m": float(e.std_m),
            "cross_track_mean_m": float(e.cross_track_mean_m),
            "cross_track_max_m": float(e.cross_track_max_m),
            "metrics": _metrics_dict(e),
            "laps": [
                {
                    "lap": lap.lap,
                    "start_s": lap.start_s,
                    "end_s": lap.end_s,
                    "samples": lap.samples,
                    "metrics": _metrics_dict(lap.errors),
                }
                for lap in self.laps
            ],
        }
        # NEES of /odom against the true pose: 3 for an honest covariance (None without both).
        has_nees = self.odom_nees.size > 0
        out["odom_nees_mean"] = float(np.mean(self.odom_nees)) if has_nees else None
        out["odom_nees_dof"] = ODOM_NEES_DOF if has_nees else None
        out.update(self.extra_metrics)
        out.update(extra)
        return out


def _metrics_dict(errors: TrackingErrors) -> dict[str, float]:
    return errors.summary()
