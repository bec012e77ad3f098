"""Build the thesis's benchmark trajectories by name or from a waypoint file."""

from __future__ import annotations

from pathlib import Path

from mecanum_trajectory.errors import TrajectoryError
from mecanum_trajectory.trajectories.base import Heading, HeadingMode, Trajectory
from mecanum_trajectory.trajectories.composition import Laps, SoftStart
from mecanum_trajectory.trajectories.limits import TrajectoryLimits, apply_limits
from mecanum_trajectory.trajectories.shapes import Circle, Lemniscate, Square
from mecanum_trajectory.trajectories.waypoints import Waypoints

TRAJECTORY_NAMES: tuple[str, ...] = ("lemniscate", "circle", "square", "excitation")
"""Built-in trajectories :func:`make_trajectory` knows by name (or give a .csv/.yaml path)."""


def make_trajectory(
    name_or_path: str | Path,
    *,
    heading: Heading | str = HeadingMode.FIXED,
    yaw_rad: float = 0.0,
    laps: int = 1,
    peak_speed_m_s: float = 0.2,
    lemniscate_a_m: float = 1.0,
    lemniscate_b_m: float = 0.5,
    circle_radius_m: float = 0.5,
    clockwise: bool = True,
    square_side_m: float = 1.0,
    accel_m_s2: float = 0.25,
    turn_rate_rad_s: float = 1.0,
    ramp_s: float = 2.0,
    limits: TrajectoryLimits | None = None,
    fit_to_limits: bool = False,
) -> Trajectory:
    """Build a trajectory by name, defaulting to the thesis's benchmark set.

    Defaults: lemniscate a = 1.0 m, b = 0.5 m; circle r = 0.5 m; square side 1.0 m; one lap; peak
    reference speed 0.2 m/s (inside the thesis's V_max = 0.22 m/s). The lemniscate and the circle
    get a :class:`SoftStart` ramp of ``ramp_s`` (0 for none) at the start and end of all laps;
    the square and waypoints start and stop at rest by construction.

    Args:
        name_or_path: ``lemniscate``, ``circle``, ``square``, or a ``.csv`` / ``.yaml`` file.
        heading: ``fixed``, ``tangent`` (or the :class:`HeadingMode`), or a yaw function.
        yaw_rad: The fixed yaw, or the offset added to the direction of travel, rad.
        laps: Number of laps (>= 1).
        peak_speed_m_s: Largest reference speed (cruise speed of the square / waypoints), m/s.
        lemniscate_a_m: Lemniscate half width, m.
        lemniscate_b_m: Lemniscate half height, m.
        circle_radius_m: Circle radius, m.
        clockwise: Circle direction (the thesis's equations run clockwise).
        square_side_m: Square side, m.
        accel_m_s2: Peak acceleration of the square's sides, m/s^2.
        turn_rate_rad_s: Top yaw rate of the square's corner turns (tangent heading), rad/s.
        ramp_s: Soft start/stop ramp of the lemniscate and circle, s.
        limits: Limits to check the result against (None: the thesis's Table I).
        fit_to_limits: Slow the trajectory down to fit instead of raising.

    Raises:
        TrajectoryError: Unknown name, bad parameter, or (with ``InfeasibleTrajectoryError``) a
            reference outside the limits.
    """
    if isinstance(heading, str):
        try:
            heading = HeadingMode(heading.strip().lower())
        except ValueError:
            allowed = ", ".join(m.value for m in HeadingMode)
            msg = f"unknown heading mode {heading!r}; allowed: {allowed}"
            raise TrajectoryError(msg) from None
    limits = limits if limits is not None else TrajectoryLimits()
    text = str(name_or_path).strip()
    key = text.lower()
    base: Trajectory
    if key == "lemniscate":
        base = Lemniscate(
            lemniscate_a_m, lemniscate_b_m, peak_speed_m_s=peak_speed_m_s, heading=heading,
            yaw_rad=yaw_rad,
        )  # fmt: skip
    elif key == "circle":
        base = Circle(
            circle_radius_m, peak_speed_m_s=peak_speed_m_s, clockwise=clockwise,
            heading=heading, yaw_rad=yaw_rad,
        )  # fmt: skip
    elif key == "square":
        base = Square(
            square_side_m, cruise_speed_m_s=peak_speed_m_s, accel_m_s2=accel_m_s2,
            turn_rate_rad_s=turn_rate_rad_s, heading=heading, yaw_rad=yaw_rad,
        )  # fmt: skip
    elif key == "excitation":
        from mecanum_trajectory.excitation import Excitation  # noqa: PLC0415 (imports this)

        base = Excitation()
    elif Path(text).suffix.lower() in (".csv", ".yaml", ".yml"):
        base = Waypoints.from_file(
            text, cruise_speed_m_s=peak_speed_m_s, heading=heading, yaw_rad=yaw_rad
        )
    else:
        msg = (
            f"unknown trajectory {text!r}; use one of {', '.join(TRAJECTORY_NAMES)} "
            "or a waypoint file (.csv, .yaml)"
        )
        raise TrajectoryError(msg)

    def repeated(n: int) -> Trajectory:
        traj: Trajectory = Laps(base, n) if n != 1 else base
        if key in ("lemniscate", "circle") and ramp_s > 0.0:
            traj = SoftStart(traj, ramp_s)
        return traj

    # Two laps show every peak that N laps have (the ramps, a lap boundary), so check those and
    # slow the N-lap trajectory by the same factor: uniform slow-down commutes with repetition.
    proxy = repeated(min(laps, 2))
    apply_limits(proxy, limits, fit_to_limits=fit_to_limits)
    traj = repeated(laps)
    traj.scale_time(proxy.time_scale)
    return traj
