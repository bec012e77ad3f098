"""Figures of one analysed run (matplotlib, Agg backend: no display needed).

Like the thesis's Figs 15-16, 19-20 and 23-24: the path in the plane (reference and actual), the
linear and angular velocities over time (commanded and measured), and the error over time.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib as mpl

mpl.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from mecanum_bringup.analysis.result import BagAnalysis

_MAX_POINTS = 20_000  # a line of an hour at 100 Hz is thinned to this many points


def _thin(n: int) -> slice:
    return slice(None, None, max(1, n // _MAX_POINTS))


def _title(result: BagAnalysis) -> str:
    name = result.trajectory or result.bag.name
    heading = f", heading {result.heading}" if result.heading else ""
    return f"{name}{heading} ({result.actual_topic})"


def plot_xy(result: BagAnalysis, path: Path) -> Path:
    """Reference and actual path in the plane, start and end marked, equal axes."""
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    ref, act = result.reference_xyyaw, result.actual_xyyaw
    k = _thin(len(ref))
    ax.plot(ref[k, 0], ref[k, 1], "--", color="tab:blue", lw=1.2, label="reference")
    ax.plot(act[k, 0], act[k, 1], "-", color="tab:red", lw=1.0, label="actual")
    ax.plot(*ref[0, :2], "o", color="tab:green", ms=8, label="start")
    ax.plot(*act[-1, :2], "s", color="black", ms=7, label="end (actual)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(_title(result))
    ax.grid(visible=True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_velocities(result: BagAnalysis, path: Path) -> Path:
    """vx, vy (m/s) and wz (rad/s) over time: commanded (/cmd_vel), measured, reference."""
    fig, axes = plt.subplots(3, 1, figsize=(8.0, 7.0), sharex=True)
    labels = ("$v_x$ [m/s]", "$v_y$ [m/s]", r"$\omega_z$ [rad/s]")
    series: list[tuple[str, NDArray[np.float64], NDArray[np.float64], str, str]] = []
    if result.command is not None and len(result.command.t_s):
        series.append(("commanded", result.command.t_s, result.command.twist, "-", "tab:orange"))
    series.append(("measured", result.actual_twist_t_s, result.actual_twist, "-", "tab:red"))
    series.append(
        ("reference", result.reference_twist_t_s, result.reference_twist, "--", "tab:blue")
    )
    for axis, (ax, label) in enumerate(zip(axes, labels, strict=True)):
        for name, t, values, style, color in series:
            k = _thin(len(t))
            ax.plot(t[k], values[k, axis], style, color=color, lw=1.0, label=name)
        ax.set_ylabel(label)
        ax.grid(visible=True, alpha=0.3)
    axes[0].legend(loc="best", fontsize="small", ncol=len(series), framealpha=0.8)
    axes[0].set_title(_title(result))
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_error(result: BagAnalysis, path: Path) -> Path:
    """Position error (cm) and heading error (deg) over time, lap boundaries marked."""
    fig, (ax_pos, ax_head) = plt.subplots(2, 1, figsize=(8.0, 5.5), sharex=True)
    t = result.t_s
    k = _thin(len(t))
    ax_pos.plot(t[k], 100.0 * result.error_m[k], color="tab:red", lw=1.0)
    ax_pos.axhline(100.0 * result.errors.mean_m, color="gray", ls="--", lw=0.8, label="mean")
    ax_pos.set_ylabel("position error [cm]")
    ax_pos.legend(loc="upper right", fontsize="small")
    ax_head.plot(t[k], np.degrees(result.heading_error_rad[k]), color="tab:purple", lw=1.0)
    ax_head.set_ylabel("heading error [deg]")
    ax_head.set_xlabel("time [s]")
    for lap in result.laps[1:]:
        for ax in (ax_pos, ax_head):
            ax.axvline(lap.start_s, color="black", lw=0.6, alpha=0.5)
    for ax in (ax_pos, ax_head):
        ax.grid(visible=True, alpha=0.3)
    ax_pos.set_title(_title(result))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_figures(result: BagAnalysis, out_dir: Path) -> dict[str, Path]:
    """All figures of one run as PNG files in ``out_dir``; returns name -> path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    return {
        "xy": plot_xy(result, out_dir / "xy.png"),
        "velocity": plot_velocities(result, out_dir / "velocity.png"),
        "error": plot_error(result, out_dir / "error.png"),
    }
