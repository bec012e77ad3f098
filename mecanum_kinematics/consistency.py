"""Is a covariance honest? The normalised estimation error squared (NEES) and its chi-square band.

For a consistent estimator the NEES ``e^T P^-1 e`` of a k-dimensional error is chi-square with k
degrees of freedom (mean k). Averaged over N independent runs, ``N * mean`` is chi-square with
``N k`` degrees of freedom, so the average lies in :func:`nees_band` 95 % of the time (Bar-Shalom,
Li, Kirubarajan, *Estimation with Applications to Tracking and Navigation*, 5.4).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

POSE_NEES_DOF = 3
"""x, y, yaw."""

_Z_975 = 1.959963984540054  # the standard normal's 97.5 % quantile


def pose_nees(error_xyyaw: ArrayLike, covariance: ArrayLike) -> FloatArray:
    """NEES of planar pose errors.

    Args:
        error_xyyaw: Estimate minus truth, yaw wrapped to (-pi, pi], shape (N, 3) or (3,).
        covariance: The estimate's covariance of ``(x, y, yaw)``, shape (N, 3, 3) or (3, 3).

    Returns:
        Shape (N,) (or () for one pose); NaN where the covariance is singular or not finite.
    """
    e = np.asarray(error_xyyaw, dtype=np.float64)
    p = np.asarray(covariance, dtype=np.float64)
    single = e.ndim == 1
    e = np.atleast_2d(e)
    p = p.reshape(-1, 3, 3)
    if e.shape[1:] != (3,) or p.shape[0] != e.shape[0]:
        msg = f"need errors (N, 3) and covariances (N, 3, 3), got {e.shape} and {p.shape}"
        raise ValueError(msg)
    out = np.full(e.shape[0], np.nan)
    finite = np.all(np.isfinite(p), axis=(1, 2)) & np.all(np.isfinite(e), axis=1)
    well = finite & (np.linalg.det(np.where(finite[:, None, None], p, np.eye(3))) > 0.0)
    if np.any(well):
        solved = np.linalg.solve(p[well], e[well][:, :, None])[:, :, 0]
        out[well] = np.einsum("ij,ij->i", e[well], solved)
    return out[0] if single else out


def chi2_quantile(probability: float, dof: int) -> float:
    """Quantile of the chi-square distribution (Wilson-Hilferty).

    Within 0.1 % of the exact quantile for ``dof >= 30`` (every band of 10 runs or more of 3
    degrees of freedom); for 3 degrees of freedom its 2.5 % quantile is 16 % low.
    """
    if not 0.0 < probability < 1.0 or dof < 1:
        msg = f"need 0 < probability < 1 and dof >= 1, got {probability!r}, {dof!r}"
        raise ValueError(msg)
    z = _normal_quantile(probability)
    a = 2.0 / (9.0 * dof)
    return float(dof * (1.0 - a + z * math.sqrt(a)) ** 3)


def nees_band(runs: int, dof: int = POSE_NEES_DOF) -> tuple[float, float]:
    """The two-sided 95 % band of the NEES averaged over ``runs`` independent runs."""
    if runs < 1:
        msg = f"runs must be >= 1, got {runs!r}"
        raise ValueError(msg)
    total = runs * dof
    return chi2_quantile(0.025, total) / runs, chi2_quantile(0.975, total) / runs


def _normal_quantile(p: float) -> float:
    """The standard normal quantile by bisection on erf (exact to ~1e-12)."""
    if p == 0.975:
        return _Z_975
    low, high = -10.0, 10.0
    for _ in range(100):
        mid = 0.5 * (low + high)
        if 0.5 * (1.0 + math.erf(mid / math.sqrt(2.0))) < p:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)
