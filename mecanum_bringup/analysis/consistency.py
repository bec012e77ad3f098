"""Is ``/odom``'s covariance honest? Its NEES against the true pose, where the bag has one.

For each ``/odom`` message the true pose (``/ground_truth/odom``, interpolated at its stamp) gives
the error ``e``; the NEES ``e^T P^-1 e`` with the message's own ``(x, y, yaw)`` covariance ``P``
has mean 3 for an honest odometry (:mod:`mecanum_kinematics.consistency`). Messages with a
singular covariance (the first, at the start pose) are left out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mecanum_bringup.bagio import OdometryArrays
from mecanum_kinematics.consistency import POSE_NEES_DOF, pose_nees

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class NeesSeries:
    """NEES of an odometry against the truth.

    Attributes:
        t_s: Stamp of each value, s (absolute, the bag's clock).
        nees: NEES of each ``/odom`` message inside the truth's time span, shape (N,).
        error_xyyaw: ``/odom`` minus the truth at each value (yaw wrapped), shape (N, 3).
        dof: Degrees of freedom (3: x, y, yaw).
    """

    t_s: FloatArray
    nees: FloatArray
    error_xyyaw: FloatArray
    dof: int = POSE_NEES_DOF

    @property
    def mean(self) -> float | None:
        """Mean NEES over the run (None when there is no value)."""
        return float(np.mean(self.nees)) if self.nees.size else None


def _seconds(odom: OdometryArrays) -> FloatArray:
    stamps = odom.stamp_ns if np.any(odom.stamp_ns) else odom.log_time_ns
    return stamps.astype(np.float64) * 1e-9


def odometry_nees(odom: OdometryArrays, truth: OdometryArrays) -> NeesSeries:
    """The NEES series of ``odom`` (with its pose covariances) against ``truth``."""
    t_odom, t_true = _seconds(odom), _seconds(truth)
    if len(odom) == 0 or len(truth) < 2:
        return NeesSeries(np.zeros(0), np.zeros(0), np.zeros((0, 3)))
    order = np.argsort(t_true, kind="stable")
    t_true = t_true[order]
    keep = np.concatenate(([True], np.diff(t_true) > 0.0))
    t_true = t_true[keep]
    true_pos = truth.position[order][keep]
    true_yaw = np.unwrap(truth.yaw_rad[order][keep])
    inside = (t_odom >= t_true[0]) & (t_odom <= t_true[-1])
    t = t_odom[inside]
    error = np.column_stack(
        [
            odom.position[inside, 0] - np.interp(t, t_true, true_pos[:, 0]),
            odom.position[inside, 1] - np.interp(t, t_true, true_pos[:, 1]),
            odom.yaw_rad[inside] - np.interp(t, t_true, true_yaw),
        ]
    )
    error[:, 2] = np.angle(np.exp(1j * error[:, 2]))  # wrap to (-pi, pi]
    nees = pose_nees(error, odom.planar_pose_covariance[inside])
    finite = np.isfinite(nees)
    return NeesSeries(t[finite], nees[finite], error[finite])
