"""Fit the ``estimation:`` noise figures of robot.yaml to realistic seeded robots.

The wheel odometry's covariance (and the fusion filter's wheel update) rest on a few figures: the
per-axis scale errors of a robot as built (``scale_std``), the turn its wheels count per metre
travelled (``heading_coupling_std_rad_m``), the roller slip left after them (``slip_fraction``
of the wheel surface speed, ``slip_per_accel_s`` per m/s^2, persisting for
``slip_correlation_s``), and the gyro's rate alias (``gyro_rate_alias_std_rad_s``). This
script measures them on the lockstep graph with the realistic profile (``--realism realistic
--seed N``), seeds kept apart from those ``bench/estimation.py`` validates on (0, 1, ...):

1. **Record**: each seed's robot runs the thesis's three trajectories on wheel feedback; the bags
   hold ``/joint_states``, ``/imu`` and ``/ground_truth/odom``.
2. **Increments**: per wheel sample, the body increment the calibrated kinematics give
   (what :class:`~mecanum_kinematics.wheel_odometry.WheelOdometry` integrates) and the true body
   increment (the true pose at the same stamps, rotated into the body at the mid heading).
3. **Scale**: per robot and axis, the least-squares factor of true over odometry increments
   (all three trajectories together); ``scale_std`` is their RMS over the robots, beside what
   the ``realism: tolerances:`` give (Monte Carlo over the drawn wheel radii and spacing).
4. **Coupling**: per robot, the turn its wheels miscount per metre of forward and sideways
   travel, ``true - odo`` heading increments on ``(dx, dy)``; ``heading_coupling_std_rad_m`` is
   the tolerances' std (Monte Carlo over the drawn radii), printed beside the fitted ones.
5. **Slip**: what is left once each robot's own scale and coupling are taken out,
   ``r = true - (1 + e) odo`` (a velocity), per axis. The model the covariance uses: over a
   window ``T`` the integral of ``r`` is Gaussian with variance
   ``2 sigma^2 tau (T - tau (1 - exp(-T / tau)))``, ``sigma = k s + a |acc|`` (``s`` the wheel
   surface speed, ``acc`` the acceleration). Maximum likelihood on a grid: ``tau`` (and a first
   ``k``, ``a``) on windows of 0.5-8 s, whose growth shows it; the figures ``k``, ``a`` with
   that ``tau`` on whole runs, the horizon the end-of-run NEES checks.
6. **Gyro alias**: the true rate at a sample against the interval's mean rate.
7. **Check** (``--check``): the end-of-run NEES and heading error of the wheel-only odometry
   (gyro heading, as the drive runs it) and of the fusion filter, replayed offline on the bags
   of other seeds with the fitted figures (a replay: the robot's path is that of wheel feedback).

``python bench/fit_estimation_noise.py [--seeds 100 101 102 103] [--bags DIR]`` records (bags
already in ``DIR`` are reused) and prints the figures and their derivation;
``--check 0 1`` replays seeds 0 and 1 with them; ``--yaw-scan`` shows how the fit seeds' end
NEES moves with the heading's slip fraction (see :func:`yaw_slip_scan`).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mecanum_description import DEFAULT_ROBOT
from mecanum_kinematics.consistency import nees_band, pose_nees
from mecanum_kinematics.estimator import ImuSample
from mecanum_kinematics.frames import wrap_angle
from mecanum_kinematics.fusion import FusedOdometry
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.heading import GyroWheelOdometry, ImuYawTrack
from mecanum_kinematics.noise import EstimationNoise, ImuNoise, OdometryNoise
from mecanum_kinematics.wheel_odometry import OdometryCalibration, WheelOdometry

FloatArray = NDArray[np.float64]
TRAJECTORIES = ("lemniscate", "square", "circle")
JOINTS = ("wheel_fl_joint", "wheel_fr_joint", "wheel_rl_joint", "wheel_rr_joint")


@dataclasses.dataclass(frozen=True)
class Recording:
    """What one bag holds for the estimators, in stamp order.

    Attributes:
        label: The run's label.
        seed: The robot's seed.
        wheel_t_s: Stamps of /joint_states, (N,), s.
        wheel_q_rad: Wheel angles FL FR RL RR, (N, 4), rad.
        imu_t_s: Stamps of /imu, (M,), s.
        imu_gyro_rad_s: z rate, (M,), rad/s.
        imu_yaw_rad: Yaw of the IMU's orientation, (M,), rad.
        true_t_s: Stamps of /ground_truth/odom, (K,), s.
        true_pose: ``(x, y, unwrapped yaw)``, (K, 3).
        true_rate_rad_s: True yaw rate at each true stamp (a point sample), (K,), rad/s.
    """

    label: str
    seed: int
    wheel_t_s: FloatArray
    wheel_q_rad: FloatArray
    imu_t_s: FloatArray
    imu_gyro_rad_s: FloatArray
    imu_yaw_rad: FloatArray
    true_t_s: FloatArray
    true_pose: FloatArray
    true_rate_rad_s: FloatArray

    def truth_at(self, t_s: FloatArray) -> FloatArray:
        """The true pose interpolated at ``t_s``, (len(t_s), 3)."""
        return np.column_stack([np.interp(t_s, self.true_t_s, c) for c in self.true_pose.T])


def record(seeds: Sequence[int], root: Path) -> list[Path]:
    """Run (or reuse) the wheel-feedback runs of ``seeds``; return their bags."""
    from mecanum_bringup.run_plan import OdomSource, SimRunOptions  # noqa: PLC0415
    from mecanum_bringup.runner import run_sim  # noqa: PLC0415

    bags = []
    for seed in seeds:
        for name in TRAJECTORIES:
            options = SimRunOptions(  # type: ignore[call-arg]
                trajectory=name, odom=OdomSource.WHEEL, realism="realistic", seed=seed
            )
            out = root / options.label
            if not (out / "bag" / "metadata.yaml").exists():
                print(f"running {options.label} ...", file=sys.stderr, flush=True)
                run_sim(options, out, show_progress=False, figures=False)
            bags.append(out / "bag")
    return bags


def _stamp(msg: Any) -> float:
    return float(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)


def load(bag: Path, seed: int) -> Recording:
    """Read the estimators' inputs and the truth from a bag."""
    from mecanum_bringup import bagio  # noqa: PLC0415

    with bagio.open_bag(bag) as reader:
        joints = bagio.deserialize_all(bagio.read_raw(reader, "/joint_states"))
        imus = bagio.deserialize_all(bagio.read_raw(reader, "/imu"))
        truth = bagio.decode_odometry(bagio.read_raw(reader, "/ground_truth/odom"))
    wheel_t, wheel_q = [], []
    for msg in joints:
        names = list(msg.name)
        if all(n in names for n in JOINTS):
            wheel_t.append(_stamp(msg))
            wheel_q.append([msg.position[names.index(n)] for n in JOINTS])
    imu_t = np.array([_stamp(m) for m in imus])
    gyro = np.array([m.angular_velocity.z for m in imus])
    q = np.array(
        [[m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w] for m in imus]
    )
    yaw = np.arctan2(
        2.0 * (q[:, 3] * q[:, 2] + q[:, 0] * q[:, 1]), 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
    )
    t_true = truth.stamp_ns.astype(np.float64) * 1e-9
    order = np.argsort(t_true, kind="stable")
    keep = np.concatenate(([True], np.diff(t_true[order]) > 0.0))
    idx = order[keep]
    pose = np.column_stack(
        [truth.position[idx, 0], truth.position[idx, 1], np.unwrap(truth.yaw_rad[idx])]
    )
    w_order = np.argsort(wheel_t, kind="stable")
    i_order = np.argsort(imu_t, kind="stable")
    return Recording(
        label=bag.parent.name,
        seed=seed,
        wheel_t_s=np.asarray(wheel_t)[w_order],
        wheel_q_rad=np.asarray(wheel_q).reshape(-1, 4)[w_order],
        imu_t_s=imu_t[i_order],
        imu_gyro_rad_s=gyro[i_order],
        imu_yaw_rad=yaw[i_order],
        true_t_s=t_true[idx],
        true_pose=pose,
        true_rate_rad_s=truth.angular[idx, 2],
    )


@dataclasses.dataclass(frozen=True)
class Increments:
    """Per wheel sample of one recording (the first sample has none).

    Attributes:
        dt_s: Sample intervals, (N,), s.
        odo: Body increments of the calibrated kinematics ``(dx, dy, dyaw)``, (N, 3), m and rad.
        true: True body increments, (N, 3).
        surface_m_s: Wheel surface speed ``|vx| + |vy| + L |wz|`` of the odometry, (N,), m/s.
        accel_m_s2: Size of the odometry's linear acceleration, (N,), m/s^2.
    """

    dt_s: FloatArray
    odo: FloatArray
    true: FloatArray
    surface_m_s: FloatArray
    accel_m_s2: FloatArray


def increments(rec: Recording, geometry: MecanumGeometry, cal: OdometryCalibration) -> Increments:
    """The odometry's and the true body increments of each wheel sample."""
    dq = np.diff(rec.wheel_q_rad, axis=0)
    dt = np.diff(rec.wheel_t_s)
    odo = (geometry.inverse_jacobian @ dq.T).T * cal.as_array()
    pose = rec.truth_at(rec.wheel_t_s)
    dpos = np.diff(pose[:, :2], axis=0)
    mid = 0.5 * (pose[1:, 2] + pose[:-1, 2])
    c, s = np.cos(mid), np.sin(mid)
    true = np.column_stack(
        [c * dpos[:, 0] + s * dpos[:, 1], -s * dpos[:, 0] + c * dpos[:, 1], np.diff(pose[:, 2])]
    )
    v = odo / dt[:, None]
    surface = np.abs(v[:, 0]) + np.abs(v[:, 1]) + geometry.l_sum * np.abs(v[:, 2])
    dv = np.diff(v[:, :2], axis=0, prepend=np.zeros((1, 2)))
    accel = np.hypot(dv[:, 0], dv[:, 1]) / dt
    ok = dt > 0.0
    return Increments(dt[ok], odo[ok], true[ok], surface[ok], accel[ok])


def fit_scale(parts: Sequence[Increments]) -> FloatArray:
    """Per-axis scale error ``e`` (true = (1 + e) odo), least squares over ``parts``, (3,)."""
    odo = np.concatenate([p.odo for p in parts])
    true = np.concatenate([p.true for p in parts])
    return np.sum((true - odo) * odo, axis=0) / np.maximum(np.sum(odo * odo, axis=0), 1e-12)


def tolerance_scale_std(draws: int = 20000, seed: int = 0) -> FloatArray:
    """Std of the per-axis scale errors the ``realism: tolerances:`` give, (3,).

    A wheel of radius ``R (1 + d_i)`` scales its share of the motion by ``1 + d_i``; the
    kinematics average the four (in x, in y and in yaw alike); the yaw also scales with
    ``L_true / L``. Uniform draws as :mod:`mecanum_sim.realism` makes them.
    """
    tol = DEFAULT_ROBOT.realism.tolerances
    _, geometry = _robot()
    rng = np.random.default_rng(seed)
    d = rng.uniform(-tol.wheel_radius_rel, tol.wheel_radius_rel, (draws, 4)).mean(axis=1)
    dl = rng.uniform(-tol.lx_m, tol.lx_m, draws) + rng.uniform(-tol.ly_m, tol.ly_m, draws)
    yaw = (1.0 + d) / (1.0 + dl / geometry.l_sum) - 1.0
    return np.array([np.std(d), np.std(d), np.std(yaw)])


def tolerance_coupling_std_rad_m(draws: int = 20000, seed: int = 0) -> FloatArray:
    """Std of the heading coupling ``(kx, ky)`` the ``realism: tolerances:`` give, (2,), rad/m.

    Wheels of radius ``R (1 + d_i)`` turn at ``J v / (1 + d_i)`` for a body twist ``v``; the
    nominal kinematics read ``J+ diag(1 / (1 + d)) J v`` back, whose heading row holds the
    turn counted per metre of forward and of sideways travel (with the sign flipped: the
    coupling is what the truth has more).
    """
    tol = DEFAULT_ROBOT.realism.tolerances
    _, geometry = _robot()
    rng = np.random.default_rng(seed)
    d = rng.uniform(-tol.wheel_radius_rel, tol.wheel_radius_rel, (draws, 4))
    j, j_inv = geometry.jacobian, geometry.inverse_jacobian
    read = np.einsum("ij,nj,jk->nik", j_inv, 1.0 / (1.0 + d), j)
    return np.asarray(np.std(-read[:, 2, :2], axis=0), dtype=np.float64)


def _robot() -> tuple[Any, MecanumGeometry]:
    from mecanum_bringup.run_plan import robot_description  # noqa: PLC0415

    return robot_description(None)


def _calibration() -> OdometryCalibration:
    o = DEFAULT_ROBOT.odometry
    return OdometryCalibration(o.scale_x, o.scale_y, o.scale_yaw)


@dataclasses.dataclass(frozen=True)
class SlipFit:
    """The slip model of one axis, fitted (see the module docstring).

    Attributes:
        correlation_s: Where the residual's autocorrelation falls to 1/e, s.
        fraction: ``k``, slip velocity std per unit surface speed.
        per_accel_s: ``a``, slip velocity std per m/s^2, s.
        windows: Windows the fit used.
        nis: Mean of (window integral)^2 / model variance at the fit (1 if it fits).
    """

    correlation_s: float
    fraction: float
    per_accel_s: float
    windows: int
    nis: float


def fit_coupling(parts: Sequence[Increments]) -> FloatArray:
    """Heading coupling ``(kx, ky)``: true - odometry heading = ``kx dx + ky dy``, (2,), rad/m.

    Fitted on the body increments (dx, dy) alone: a regression on the odometry's own heading
    increment as well would fit the encoders' quantisation, which is in both sides.
    """
    odo = np.concatenate([p.odo for p in parts])
    true = np.concatenate([p.true for p in parts])
    k, *_ = np.linalg.lstsq(odo[:, :2], true[:, 2] - odo[:, 2], rcond=None)
    return np.asarray(k, dtype=np.float64)


def heading_drift(part: Increments, label: str, coupling: FloatArray) -> tuple[str, float, float]:
    """The RMS along a run of the wheels' cumulative heading error, without and with
    ``coupling`` taken out: ``(label, before, after)``, rad."""
    err = np.cumsum(part.true[:, 2] - part.odo[:, 2])
    rest = err - np.cumsum(part.odo[:, :2] @ coupling)
    return label, float(np.sqrt(np.mean(err**2))), float(np.sqrt(np.mean(rest**2)))


def residuals(
    parts: Sequence[Increments], scales: Sequence[FloatArray], couplings: Sequence[FloatArray]
) -> list[FloatArray]:
    """``r = (true - (1 + e) odo - k . (dx, dy)) / dt`` per recording (the coupling on the
    heading only), (N, 3), m/s (yaw: x L, in m/s too)."""
    _, geometry = _robot()
    out = []
    for p, e, k in zip(parts, scales, couplings, strict=True):
        r = (p.true - (1.0 + e) * p.odo) / p.dt_s[:, None]
        r[:, 2] -= p.odo[:, :2] @ k / p.dt_s
        r[:, 2] *= geometry.l_sum
        out.append(r)
    return out


WINDOWS_S = (0.5, 1.0, 2.0, 4.0, 8.0)
"""Window lengths the slip is fitted on, s: their growth shows the correlation time."""


RUN_FRACTIONS = (1.0,)
"""Long windows: these fractions of each run (the horizon the end-of-run NEES checks)."""


def _windows(
    parts: Sequence[Increments], res: Sequence[FloatArray], axis: int, *, long: bool
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per window: squared integral of r, its length, and the sums of ``s^2 dt``,
    ``s |acc| dt`` and ``acc^2 dt``, shape (W,), (W,), (W, 3). Windows of :data:`WINDOWS_S`,
    or (``long``) of :data:`RUN_FRACTIONS` of each run."""
    y, length, sums = [], [], []
    for p, r in zip(parts, res, strict=True):
        step = float(np.median(p.dt_s))
        run_s = float(np.sum(p.dt_s))
        for window_s in [f * run_s for f in RUN_FRACTIONS] if long else WINDOWS_S:
            n = max(1, round(window_s / step))
            for start in range(0, len(p.dt_s) - n + 1, n):
                w = slice(start, start + n)
                dt, s, acc = p.dt_s[w], p.surface_m_s[w], p.accel_m_s2[w]
                y.append(float(np.sum(r[w, axis] * dt)) ** 2)
                length.append(float(np.sum(dt)))
                sums.append([np.sum(s * s * dt), np.sum(s * acc * dt), np.sum(acc * acc * dt)])
    return np.asarray(y), np.asarray(length), np.asarray(sums)


def fit_slip(
    parts: Sequence[Increments],
    res: Sequence[FloatArray],
    axis: int,
    *,
    long: bool = False,
    tau_s: float | None = None,
) -> SlipFit:
    """Maximum-likelihood ``(tau, k, a)`` of one axis on windows (see :func:`_windows`).

    A Gauss-Markov slip of std ``sigma`` and correlation time ``tau`` integrates over ``T`` to a
    variance ``2 sigma^2 tau (T - tau (1 - exp(-T / tau)))``; with ``sigma = k s + a |acc|``
    changing along the window, the ``sigma^2 T`` is taken as ``sum(sigma^2 dt)``. The encoders'
    quantisation at both ends of a window is a floor under it.
    """
    y, length, sums = _windows(parts, res, axis, long=long)
    _, geometry = _robot()
    floor = 2.0 * (2.0 * math.pi / 4096.0) ** 2 / 12.0 * geometry.wheel_radius**2 / 4.0
    k_grid = np.linspace(0.0, 0.03, 301)[:, None, None]
    a_grid = np.linspace(0.0, 0.03, 61)[None, :, None]
    best = (math.inf, 0.0, 0.0, 0.0)
    taus = (0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0) if tau_s is None else (tau_s,)
    for tau in taus:
        shape = 2.0 * tau * (1.0 - tau / length * (1.0 - np.exp(-length / tau)))
        sigma2 = k_grid**2 * sums[:, 0] + 2 * k_grid * a_grid * sums[:, 1] + a_grid**2 * sums[:, 2]
        var = shape * sigma2 + floor
        nll = np.sum(np.log(var) + y / var, axis=2)
        i, j = np.unravel_index(int(np.argmin(nll)), nll.shape)
        if nll[i, j] < best[0]:
            best = (float(nll[i, j]), tau, float(k_grid[i, 0, 0]), float(a_grid[0, j, 0]))
    _, tau, k, a = best
    shape = 2.0 * tau * (1.0 - tau / length * (1.0 - np.exp(-length / tau)))
    var = shape * (k * k * sums[:, 0] + 2 * k * a * sums[:, 1] + a * a * sums[:, 2]) + floor
    return SlipFit(tau, k, a, len(y), float(np.mean(y / var)))


@dataclasses.dataclass(frozen=True)
class EndError:
    """One estimator at the end of one recording.

    Attributes:
        nees: NEES of ``(x, y, yaw)``.
        error: ``(x, y, yaw)`` error, m and rad.
        std: Square roots of the covariance's diagonal, m and rad.
        position_mean_m: Mean position error over the run (what a tracker on it would add), m.
        position_max_m: Largest position error over the run, m.
        nees_along: Mean NEES along the run (every 10th estimate after the first second,
            against the truth at its stamp): what a consumer of ``/odom`` meets at any moment.
    """

    nees: float
    error: FloatArray
    std: FloatArray
    position_mean_m: float
    position_max_m: float
    nees_along: float


def replay(rec: Recording, noise: EstimationNoise) -> dict[str, EndError]:
    """End errors of the drive's two odometries (IMU orientation heading) on ``rec``.

    The messages are fed in stamp order (an IMU sample before a wheel sample of the same
    stamp, as the wheel sample waits for the IMU data covering it).
    """
    robot, geometry = _robot()
    from mecanum_bringup.run_plan import usable_wheel_speed_rad_s  # noqa: PLC0415

    speed = usable_wheel_speed_rad_s(robot)
    cal = _calibration()
    wheels = GyroWheelOdometry(
        WheelOdometry(
            geometry,
            max_wheel_speed=speed,
            noise=noise.wheels,
            calibration=cal,
            imu_noise=noise.imu,
        ),
        gyro_timeout_s=0.1,
        track=ImuYawTrack(),
    )
    fused = FusedOdometry(
        geometry,
        imu_timeout_s=0.1,
        noise=noise,
        calibration=cal,
        max_wheel_speed=speed,
        use_orientation=True,
    )
    estimators = {"wheel": wheels, "fused": fused}
    last: dict[str, Any] = {}
    track: dict[str, list[tuple[float, float, float]]] = {name: [] for name in estimators}
    every: dict[str, list[Any]] = {name: [] for name in estimators}
    events = sorted(
        [(float(t), 0, i) for i, t in enumerate(rec.imu_t_s)]
        + [(float(t), 1, i) for i, t in enumerate(rec.wheel_t_s)]
    )
    for t, kind, i in events:
        for name, est in estimators.items():
            if kind == 0:
                imu = ImuSample(t, float(rec.imu_gyro_rad_s[i]), float(rec.imu_yaw_rad[i]))
                out = est.on_imu(imu, now_s=t)
            else:
                out = est.on_wheels(rec.wheel_q_rad[i], t, now_s=t)
            if out:
                last[name] = out[-1]
                track[name] += [(o.stamp_s, o.pose.x, o.pose.y) for o in out]
                every[name] += out
    ends = {}
    for name, sample in last.items():
        truth = rec.truth_at(np.array([sample.stamp_s]))[0]
        e = np.array([sample.pose.x, sample.pose.y, sample.pose.yaw]) - truth
        e[2] = float(wrap_angle(e[2]))
        cov = np.asarray(sample.pose_covariance)
        path = np.asarray(track[name])
        along = np.hypot(*(path[:, 1:] - rec.truth_at(path[:, 0])[:, :2]).T)
        ends[name] = EndError(
            float(pose_nees(e, cov)),
            e,
            np.sqrt(np.diag(cov)),
            float(np.mean(along)),
            float(np.max(along)),
            _nees_along(rec, every[name]),
        )
    return ends


def _nees_along(rec: Recording, samples: Sequence[Any]) -> float:
    """Mean NEES of every 10th estimate after the first second (the first have no spread)."""
    if not samples:
        return math.nan
    start = samples[0].stamp_s + 1.0
    picked = [o for o in samples if o.stamp_s >= start][::10]
    if not picked:
        return math.nan
    stamps = np.array([o.stamp_s for o in picked])
    e = np.array([[o.pose.x, o.pose.y, o.pose.yaw] for o in picked]) - rec.truth_at(stamps)
    e[:, 2] = np.angle(np.exp(1j * e[:, 2]))
    cov = np.array([np.asarray(o.pose_covariance) for o in picked])
    return float(np.mean(pose_nees(e, cov)))


def check(recordings: Sequence[Recording], noise: EstimationNoise) -> bool:
    """Print the replayed end NEES and heading errors; True if all inside / met."""
    ends: dict[str, list[EndError]] = {"wheel": [], "fused": []}
    for rec in recordings:
        got = replay(rec, noise)
        for name, end in got.items():
            ends[name].append(end)
            print(
                f"  {rec.label:<38} {name:<6} NEES {end.nees:6.2f}  error x/y/yaw "
                f"{1e3 * end.error[0]:6.1f} {1e3 * end.error[1]:6.1f} mm "
                f"{math.degrees(end.error[2]):6.3f} deg (std {1e3 * end.std[0]:5.1f} "
                f"{1e3 * end.std[1]:5.1f} mm {math.degrees(end.std[2]):6.3f} deg); along the run "
                f"{1e3 * end.position_mean_m:.1f}/{1e3 * end.position_max_m:.1f} mm mean/max"
            )
    ok = True
    for name, values in ends.items():
        low, high = nees_band(len(values))
        mean = float(np.mean([v.nees for v in values]))
        inside = low <= mean <= high
        ok &= inside
        z2 = np.mean([np.square(v.error / v.std) for v in values], axis=0)
        print(
            f"  {name:<6} mean NEES {mean:5.2f} (band {low:.2f}..{high:.2f}: "
            f"{'inside' if inside else 'OUTSIDE'}); per axis (error/std)^2 "
            f"{z2[0]:.2f} {z2[1]:.2f} {z2[2]:.2f}; mean |yaw error| "
            f"{math.degrees(float(np.mean([abs(v.error[2]) for v in values]))):.3f} deg; "
            f"NEES along the runs {float(np.mean([v.nees_along for v in values])):.2f}"
        )
    ratio = float(
        np.mean([abs(v.error[2]) for v in ends["fused"]])
        / np.mean([abs(v.error[2]) for v in ends["wheel"]])
    )
    ok &= ratio <= 0.2
    print(f"  fused / wheel-only heading error {ratio:.3f} (target <= 0.2)")
    return ok


@dataclasses.dataclass(frozen=True)
class Fit:
    """The fitted figures.

    Attributes:
        scale_errors: Per robot, the fitted scale errors ``(ex, ey)``, (R, 2).
        scale_std_fitted: RMS of the fitted ``(ex, ey)`` over the robots.
        tolerance_scale_std: Std of ``(ex, ey, eyaw)`` from ``realism: tolerances:``.
        couplings: Per robot, the fitted heading coupling ``(kx, ky)``, (R, 2), rad/m.
        coupling_std_fitted: RMS of the fitted ``(kx, ky)`` over the robots, rad/m.
        tolerance_coupling_std: Std of ``(kx, ky)`` from ``realism: tolerances:``, rad/m.
        heading_drift: Per recording, its label and the RMS over the run of the wheels'
            cumulative heading error without and with its robot's coupling taken out, rad.
        short_slip: Per axis (x, y, yaw), the slip fit on windows of :data:`WINDOWS_S` (yaw
            in m/s at the lever ``L``): the correlation times.
        long_slip: Per axis, the slip fit on whole runs with those correlation times: the
            figures (the horizon the end-of-run NEES checks).
        rate_alias_std_rad_s: :func:`rate_alias_std_rad_s`.
    """

    scale_errors: FloatArray
    scale_std_fitted: tuple[float, float]
    tolerance_scale_std: FloatArray
    couplings: FloatArray
    coupling_std_fitted: tuple[float, float]
    tolerance_coupling_std: FloatArray
    heading_drift: list[tuple[str, float, float]]
    short_slip: tuple[SlipFit, SlipFit, SlipFit]
    long_slip: tuple[SlipFit, SlipFit, SlipFit]
    rate_alias_std_rad_s: float


def fit(recordings: Sequence[Recording]) -> Fit:
    """Fit the scale, coupling and slip figures (module docstring, steps 2 to 5)."""
    _, geometry = _robot()
    cal = _calibration()
    parts = [increments(r, geometry, cal) for r in recordings]
    seeds = sorted({r.seed for r in recordings})
    per_robot, coupling = [], []
    for seed in seeds:
        own = [p for p, r in zip(parts, recordings, strict=True) if r.seed == seed]
        e = fit_scale(own)
        e[2] = 0.0  # fixed-heading runs do not turn: no yaw scale to see
        per_robot.append(e[:2])
        coupling.append(fit_coupling(own))
    by_seed = dict(zip(seeds, per_robot, strict=True))
    k_by_seed = dict(zip(seeds, coupling, strict=True))
    scales = [np.array([*by_seed[r.seed], 0.0]) for r in recordings]
    res = residuals(parts, scales, [k_by_seed[r.seed] for r in recordings])
    short = tuple(fit_slip(parts, res, axis) for axis in range(3))
    long = tuple(
        fit_slip(parts, res, axis, long=True, tau_s=short[axis].correlation_s) for axis in range(3)
    )
    errors = np.asarray(per_robot)
    sx, sy = np.sqrt(np.mean(errors**2, axis=0)).tolist()
    ks = np.asarray(coupling)
    kx, ky = np.sqrt(np.mean(ks**2, axis=0)).tolist()
    return Fit(
        errors,
        (sx, sy),
        tolerance_scale_std(),
        ks,
        (kx, ky),
        tolerance_coupling_std_rad_m(),
        [
            heading_drift(p, r.label, k_by_seed[r.seed])
            for p, r in zip(parts, recordings, strict=True)
        ],
        (short[0], short[1], short[2]),
        (long[0], long[1], long[2]),
        rate_alias_std_rad_s(recordings),
    )


def report(result: Fit, seeds: Sequence[int]) -> None:
    """Print the fit and how it was derived."""
    print(f"fit on realistic seeded robots {', '.join(map(str, seeds))} (3 trajectories each)")
    print("scale errors of the calibrated kinematics, per robot (true / odometry - 1):")
    for seed, (ex, ey) in zip(seeds, result.scale_errors, strict=True):
        print(f"  seed {seed}: ex {100 * ex:+.3f} %  ey {100 * ey:+.3f} %")
    sx, sy = result.scale_std_fitted
    tx, ty, tyaw = result.tolerance_scale_std
    print(
        f"  RMS over robots: ex {100 * sx:.3f} %, ey {100 * sy:.3f} % (the tolerances alone: "
        f"{100 * tx:.3f} %, {100 * ty:.3f} %; yaw {100 * tyaw:.3f} %, not seen at fixed heading)"
    )
    print("heading coupling per robot (true - odometry heading per metre of dx, dy):")
    for seed, (kx, ky) in zip(seeds, result.couplings, strict=True):
        print(f"  seed {seed}: kx {kx:+.4f}  ky {ky:+.4f} rad/m")
    cx, cy = result.coupling_std_fitted
    qx, qy = result.tolerance_coupling_std
    print(
        f"  RMS over robots: kx {cx:.4f}, ky {cy:.4f} rad/m (the tolerances alone: "
        f"{qx:.4f}, {qy:.4f})"
    )
    print("the wheels' cumulative heading error along each run (RMS), without -> with coupling:")
    for label, before, after in result.heading_drift:
        print(f"  {label:<38} {math.degrees(before):.2f} -> {math.degrees(after):.2f} deg")
    print("roller slip left after each robot's scale and coupling (yaw as a velocity at L):")
    for label, fits in (
        (f"windows of {', '.join(f'{w:g}' for w in WINDOWS_S)} s", result.short_slip),
        ("whole runs, with those correlation times", result.long_slip),
    ):
        print(f"  {label}:")
        for axis, f in zip(("x", "y", "yaw"), fits, strict=True):
            print(
                f"    {axis:<4} tau {f.correlation_s:4.2f} s  k {f.fraction:.4f}  "
                f"a {f.per_accel_s:.4f} s  (k^2 tau {f.fraction**2 * f.correlation_s:.2e} s; "
                f"{f.windows} windows, mean normalised square {f.nis:.2f})"
            )
    print(f"gyro: rate alias std {result.rate_alias_std_rad_s:.2e} rad/s (truth, pooled)")
    noise = noise_of(result)
    w, g = noise.wheels, noise.imu
    print("estimation: figures (robot.yaml):")
    print(f"  slip_fraction: [{', '.join(f'{v:.4f}' for v in w.slip_fraction)}]")
    print(f"  slip_per_accel_s: [{', '.join(f'{v:.4f}' for v in w.slip_per_accel_s)}]")
    print(f"  slip_correlation_s: [{', '.join(f'{v:.2f}' for v in w.slip_correlation_s)}]")
    print(f"  scale_std: [{', '.join(f'{v:.4f}' for v in w.scale_std)}]")
    print(
        "  heading_coupling_std_rad_m: "
        f"[{', '.join(f'{v:.4f}' for v in w.heading_coupling_std_rad_m)}]"
    )
    print(f"  gyro_rate_alias_std_rad_s: {g.rate_alias_std_rad_s:.2e}")


def rate_alias_std_rad_s(recordings: Sequence[Recording]) -> float:
    """Std of the true yaw rate at a sample about the interval's mean rate, pooled, rad/s.

    The board reports the rate it samples at the end of each state interval (the simulated IMU
    as the firmware's: a point in time), the wheels and the heading integrate it over the
    interval; between them lies the chassis' rate wobble (the rollers), which the sampling
    aliases into the heading. Measured on the truth alone (no sensor noise in it).
    """
    parts = []
    for r in recordings:
        mean = np.diff(r.true_pose[:, 2]) / np.diff(r.true_t_s)
        parts.append(r.true_rate_rad_s[1:] - mean)
    return float(np.sqrt(np.mean(np.square(np.concatenate(parts)))))


YAW_SLIP_GRID = (0.0007, 0.0014, 0.0021, 0.0028, 0.0035, 0.0042)
"""Heading slip fractions the consistency scan tries (around the fitted 0.0028)."""


def yaw_slip_scan(
    recordings: Sequence[Recording], result: Fit, grid: Sequence[float] = YAW_SLIP_GRID
) -> list[tuple[float, float, float]]:
    """The replayed end NEES of both odometries on ``recordings`` for each heading slip fraction.

    The fusion filter weighs the wheels' heading against the gyro's with this figure; the scan
    (``--yaw-scan``) shows how the end-of-run consistency moves with it.

    Returns:
        Per grid value ``(fraction, wheel-only NEES, fused NEES)``.
    """
    table = []
    for k in grid:
        noise = noise_of(result, yaw_slip_fraction=k)
        ends: dict[str, list[float]] = {"wheel": [], "fused": []}
        for rec in recordings:
            for name, end in replay(rec, noise).items():
                ends[name].append(end.nees)
        table.append((k, float(np.mean(ends["wheel"])), float(np.mean(ends["fused"]))))
    return table


HEADING_SLIP_CORRELATION_S = 2.0
"""The heading slip's correlation time, s: not the fit's (0.1 s), for the fused feedback loop.

Statistically the heading's slip is short-lived once the coupling is out; but in a yaw
transient the wheels' heading rate lags the chassis' by 20-40 ms (one to two samples), which
no white slip describes. Told 0.1 s, the filter follows the wheels' rate and the heading loop of a
tracker on it oscillates at ~3 Hz: fused feedback on lemniscate seeds 1-3 erred by 48, 75, 42
mm (mean) against 11, 9, 12 mm with 2 s (2026-12-25, docs/odometry.md). With 2 s the wheels
tell the filter the heading's slow course, the gyro its fast changes."""


def noise_of(result: Fit, *, yaw_slip_fraction: float | None = None) -> EstimationNoise:
    """The packaged noise with the fitted figures in place of its own.

    The slip takes the whole-run fit (for x and y the larger of the two on every horizon; the
    heading's, with each robot's coupling taken out, is the same on windows and whole runs).
    Before the coupling was modelled, the heading's slip read 0.0039 on windows and 0.0007 on
    whole runs: the coupling's error follows the path and comes back with it, and no random
    walk describes both. The heading's correlation time is
    :data:`HEADING_SLIP_CORRELATION_S`, not the fit's. The coupling's prior is the tolerances'
    figure (a population std; four fitted robots are too few to replace it).

    Args:
        result: The fit.
        yaw_slip_fraction: The heading's slip fraction (None: the windows' fit's).
    """
    k = tuple(s.fraction for s in result.long_slip)
    if yaw_slip_fraction is not None:
        k = (k[0], k[1], yaw_slip_fraction)
    a = tuple(s.per_accel_s for s in result.long_slip)
    tau = tuple(s.correlation_s for s in result.long_slip)
    tau = (tau[0], tau[1], HEADING_SLIP_CORRELATION_S)
    wheels = dataclasses.replace(
        OdometryNoise(),
        slip_fraction=(k[0], k[1], k[2]),
        slip_per_accel_s=(a[0], a[1], a[2]),
        slip_correlation_s=(tau[0], tau[1], tau[2]),
        scale_std=(*result.scale_std_fitted, float(result.tolerance_scale_std[2])),
        heading_coupling_std_rad_m=(
            float(result.tolerance_coupling_std[0]),
            float(result.tolerance_coupling_std[1]),
        ),
    )
    imu = dataclasses.replace(ImuNoise(), rate_alias_std_rad_s=result.rate_alias_std_rad_s)
    return EstimationNoise(wheels, imu)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[100, 101, 102, 103])
    parser.add_argument("--bags", type=Path, default=Path("runs/fit_estimation"))
    parser.add_argument("--check", type=int, nargs="*", default=None, help="seeds to replay")
    parser.add_argument(
        "--yaw-scan", action="store_true", help="end NEES of the fit seeds against k_yaw"
    )
    args = parser.parse_args(argv)
    start = time.perf_counter()
    bags = record(args.seeds, args.bags)
    recordings = [load(b, int(b.parent.name.rsplit("seed", 1)[1])) for b in bags]
    result = fit(recordings)
    report(result, args.seeds)
    if args.yaw_scan:
        print("heading slip fraction against the fit seeds' replayed end NEES (3 = honest):")
        for k, wheel, fused in yaw_slip_scan(recordings, result):
            print(f"  k_yaw {k:.4f}: wheel-only {wheel:.2f}, fused {fused:.2f}")
    noise = noise_of(result)
    ok = True
    if args.check is not None:
        seeds = args.check or [0, 1]
        checked = [
            load(b, int(b.parent.name.rsplit("seed", 1)[1])) for b in record(seeds, args.bags)
        ]
        print(f"replay on seeds {seeds} with the fitted figures:")
        ok = check(checked, noise)
    print(f"{time.perf_counter() - start:.0f} s wall")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
