"""A constraint-aware model-predictive tracker: a linear time-varying QP solved with OSQP (pure).

At each control step the controller chooses the body-twist commands ``c_0 .. c_{N-1}`` of the
next ``N`` periods (``N = horizon_steps``) that minimise

    sum_j |p_{j+1} - p_ref,j+1|^2_Q  +  |J d_j|^2 r  +  |J (d_j - d_{j-1})|^2 s,
    d_j = c_j - c_ref,j  (the correction: the command's deviation from the reference's twist)

(terminal pose weight ``terminal_factor`` Q; ``d_{-1}`` is the last command sent less the
reference twist it was planned for), subject to hard limits on every wheel speed
``|J c_j| <= w_max``, every wheel acceleration ``|J (c_j - c_{j-1})| <= a_max dt`` (``c_{-1}`` is
the last command sent), the yaw rate ``|wz| <= W_max`` and the linear speed ``|(vx, vy)| <= V_max``
(an inscribed 16-gon with its corners on the body axes). ``J`` is the wheel Jacobian (wheel
speeds from twist), so ``r`` and ``s`` weigh rad/s of wheel speed.

The rate weight ``s`` sets how fast the correction may change, and so the loop's bandwidth: with
``s`` small next to Q (it was 1e-2 against 1e6) the plan removes a measured error within one
period, a deadbeat loop. Its sensitivity to a disturbance is ``|1 - z^-1|``, up to 2 at 25 Hz: it
doubled the simulated rollers' ripple (8-17 Hz at 0.1-0.2 m/s) and, since a small wheel-speed step
moves the simulated body up to 1.5-1.8 times as far in its first period as the kinematics say (the
body overshoots while the rollers spin up, then settles 10 ms (translation) to 15 ms (heading) of
the new speed ahead), its heading rang at 25 Hz (3 arcmin, 0.2-0.4 mm of position). The default
``s`` = 0.3 keeps that mismatch and the ripple inside the loop's margin. Weighing the correction's
rate rather than the command's leaves the reference's own accelerations free.

The model, per period ``dt``:

* the servo's first-order lag ``tau``: the body twist ``v`` the wheels deliver follows the command,
  ``v_{j+1} = a v_j + (1 - a) c_j`` with ``a = exp(-dt / tau)``; over the period the mean twist is
  ``beta v_j + (1 - beta) c_j`` with ``beta = tau (1 - a) / dt``;
* the body-frame kinematics, exact for a constant twist: the pose moves along its arc,
  ``p_{j+1} = p_j + dt sinc(dyaw / 2) R(yaw_j + dyaw / 2) v_mean``, ``yaw_{j+1} = yaw_j + dt wz``,
  linearised in the yaw about the reference (hence time-varying);
* the link latency ``L``: the commands already sent and not yet in effect (``round(L / dt)`` of
  them) move the measured pose forward before the first decision takes effect;
* the dead time ``d`` of the wheels' response: its whole periods count as latency, the rest
  ``d'`` within the period, where the command before still acts for ``d'`` (see
  :class:`PeriodResponse`): what the link's delay to the servos is in lockstep, where the pose
  and the command share a stamp.

The dense (condensed) QP has ``3 N`` variables and a constant constraint matrix; only the cost and
the bounds change between steps, so OSQP keeps its factorisation pattern and is warm-started with
the previous solution shifted by one step. A solve that fails or runs out of time is reported
(``solved`` False) and the caller falls back to the feedback law. Deterministic: the same inputs
give the same commands (OSQP's adaptive step is set to a fixed interval, not a time-based one, and
``time_limit_s = 0`` disables the only wall-clock dependence).
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from mecanum_description import DEFAULT_ROBOT
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.odometry import Pose2D, arc_displacement
from mecanum_trajectory.errors import ControllerError
from mecanum_trajectory.trajectories import Trajectory

FloatArray = NDArray[np.float64]

SERVO_TIME_CONSTANT_S = 0.0
"""The default modelled servo lag, s. The simulated XL430 (robot.yaml: 1.4 N.m on 0.001 kg m^2
of reflected inertia) reaches a 3 rad/s step within 6 ms, torque-limited rather than first-order;
modelling it as a 4 ms first-order lag made the MPC's error on the ideal robot twice as large as
without (bench/tracking.py --mpc), so the default models none. Set ``servo_time_constant`` to
the identified value for a slower servo (a real one under load, the realistic profile)."""

_POLYGON_SIDES = 16
# "Solved inaccurate" is within ten times the tolerances: a usable plan, whose first command is
# clipped into the limits like any other (see MpcController._within_limits).
_SOLVED = (int(osqp.SolverStatus.OSQP_SOLVED), int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE))


@dataclass(frozen=True)
class MpcConfig:
    """Model, horizon, weights and limits of the model-predictive tracker.

    Attributes:
        geometry: Robot geometry (the wheel Jacobian).
        control_rate_hz: Commands per second; the model's step is its period.
        horizon_steps: Control periods predicted, N.
        latency_s: Pose measurement to command effect, s (whole periods are modelled).
        servo_time_constant_s: First-order lag of the wheel speed behind its command, s (0: none).
        dead_time_s: Delay of the wheels' response behind a command beyond ``latency_s``, s (the
            link's delay to the servos, under a period in lockstep: 0: none). Whole periods
            of it are modelled like latency, the rest inside the period (the command before
            acts for that long first).
        max_wheel_speed_rad_s: Hard limit on every wheel speed command.
        max_wheel_accel_rad_s2: Hard limit on every wheel's command change per second.
        max_linear_speed_m_s: Hard limit on |(vx, vy)|.
        max_angular_speed_rad_s: Hard limit on |wz|.
        position_weight_1_m2: Q of the position error, 1/m^2.
        yaw_weight_1_rad2: Q of the heading error, 1/rad^2.
        input_weight: r, on the wheel-speed deviation from the reference's, 1/(rad/s)^2.
        rate_weight: s, on the change per period of the wheel speeds' deviation from the
            reference's, 1/(rad/s)^2: the loop's bandwidth (see the module's notes).
        terminal_factor: Weight of the last predicted pose relative to Q.
        disturbance_gain: Share of each period's prediction error added to the estimate of the
            velocity the model misses (slip, a servo slower than modelled), which the
            prediction then includes: integral action without a windup (0: off). 0.05: a
            time constant of 20 periods, below the loop's bandwidth (0.1 with the rate weight
            of 1e-2 before).
        time_limit_s: OSQP's wall-clock limit per solve, s (0: none; lockstep stays
            deterministic only without one).
        max_iterations: OSQP's iteration limit per solve.
    """

    geometry: MecanumGeometry = field(
        default_factory=lambda: MecanumGeometry(
            DEFAULT_ROBOT.wheel.radius_m, DEFAULT_ROBOT.chassis.lx_m, DEFAULT_ROBOT.chassis.ly_m
        )
    )
    control_rate_hz: float = 50.0
    horizon_steps: int = 25
    latency_s: float = 0.0
    servo_time_constant_s: float = SERVO_TIME_CONSTANT_S
    dead_time_s: float = 0.0
    max_wheel_speed_rad_s: float = DEFAULT_ROBOT.servo.velocity_limit_rad_s
    max_wheel_accel_rad_s2: float = DEFAULT_ROBOT.limits.max_wheel_acceleration_rad_s2
    max_linear_speed_m_s: float = DEFAULT_ROBOT.limits.max_linear_speed_m_s
    max_angular_speed_rad_s: float = DEFAULT_ROBOT.limits.max_angular_speed_rad_s
    position_weight_1_m2: float = 1e6
    yaw_weight_1_rad2: float = 1e5
    input_weight: float = 1e-2
    rate_weight: float = 0.3
    terminal_factor: float = 1.0
    disturbance_gain: float = 0.05
    time_limit_s: float = 0.0
    max_iterations: int = 4000

    def __post_init__(self) -> None:
        positive = (
            "control_rate_hz", "max_wheel_speed_rad_s", "max_wheel_accel_rad_s2",
            "max_linear_speed_m_s", "max_angular_speed_rad_s", "position_weight_1_m2",
            "terminal_factor",
        )  # fmt: skip
        nonnegative = (
            "latency_s", "servo_time_constant_s", "dead_time_s", "yaw_weight_1_rad2",
            "input_weight", "rate_weight", "time_limit_s", "disturbance_gain",
        )  # fmt: skip
        for name in (*positive, *nonnegative):
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            ok = (
                ok
                and math.isfinite(value)
                and (value > 0.0 or (name in nonnegative and value == 0))
            )
            if not ok:
                bound = ">= 0" if name in nonnegative else "> 0"
                msg = f"MpcConfig.{name} must be a finite number {bound}, got {value!r}"
                raise ControllerError(msg)
        for name in ("horizon_steps", "max_iterations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                msg = f"MpcConfig.{name} must be an integer >= 1, got {value!r}"
                raise ControllerError(msg)

    @property
    def period_s(self) -> float:
        """Control period, s."""
        return 1.0 / self.control_rate_hz

    @property
    def latency_steps(self) -> int:
        """Whole control periods of delay modelled: the latency's, rounded, and the dead time's."""
        return round(self.latency_s * self.control_rate_hz) + self._dead_periods

    @property
    def dead_fraction_s(self) -> float:
        """The dead time less its whole periods: the delay within a period, s."""
        return max(0.0, self.dead_time_s - self._dead_periods * self.period_s)

    @property
    def _dead_periods(self) -> int:
        # The small margin keeps a dead time of exactly k periods at k (no float round-off).
        return math.floor(self.dead_time_s * self.control_rate_hz + 1e-9)


@dataclass(frozen=True)
class MpcStep:
    """One solve.

    Attributes:
        twist: The first command ``(vx, vy, wz)`` (zeros when not solved).
        solved: OSQP found the optimum; False: the caller must fall back.
        status: OSQP's status text.
        iterations: OSQP's iterations.
        predicted: Predicted poses ``(x, y, yaw)`` after each period, shape (N, 3).
        reference: Reference poses at the same times, shape (N, 3).
        plan: All N commands of the solution, shape (3 N,) (zeros when not solved).
    """

    twist: FloatArray
    solved: bool
    status: str
    iterations: int
    predicted: FloatArray
    reference: FloatArray
    plan: FloatArray


@dataclass(frozen=True)
class PeriodResponse:
    """How the delivered twist answers the commands over one period (per axis, linear).

    Over a period the command before (``prev``) still acts for the dead time ``d``, then the new
    one (``cmd``); the delivered twist ``v`` follows whichever acts with the first-order lag
    ``tau``. Exact for piecewise-constant commands:
    ``v' = decay v + prev_gain prev + gain cmd`` at the period's end and
    ``mean = mean_velocity v + mean_prev prev + mean_command cmd`` over it.
    """

    decay: float
    prev_gain: float
    gain: float
    mean_velocity: float
    mean_prev: float
    mean_command: float

    @classmethod
    def of(cls, period_s: float, time_constant_s: float, dead_s: float) -> PeriodResponse:
        """The response of a lag ``time_constant_s`` behind a delay ``dead_s`` < ``period_s``."""
        dt, tau, d = period_s, time_constant_s, dead_s

        def fall(h: float) -> float:  # exp(-h / tau); no lag: the twist is the command at once
            return math.exp(-h / tau) if tau > 0.0 else (1.0 if h == 0.0 else 0.0)

        e1, e2 = fall(d), fall(dt - d)
        k1, k2 = tau * (1.0 - e1), tau * (1.0 - e2)  # integrals of the lag's memory, s
        return cls(
            decay=e1 * e2,
            prev_gain=e2 * (1.0 - e1),
            gain=1.0 - e2,
            mean_velocity=(k1 + k2 * e1) / dt,
            mean_prev=(d - k1 + k2 * (1.0 - e1)) / dt,
            mean_command=(dt - d - k2) / dt,
        )

    def step(
        self, velocity: FloatArray, prev: FloatArray, command: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """The twist at the period's end and its mean over the period."""
        end = self.decay * velocity + self.prev_gain * prev + self.gain * command
        mean = self.mean_velocity * velocity + self.mean_prev * prev + self.mean_command * command
        return end, mean


class QpModel:
    """The condensed LTV QP of one step, built from the reference and the start state (pure).

    Kept apart from the solver so that tests can inspect the QP's matrices.

    Args:
        config: Model, horizon, weights, limits.
    """

    def __init__(self, config: MpcConfig) -> None:
        self.config = config
        dt, n = config.period_s, config.horizon_steps
        self.response = PeriodResponse.of(dt, config.servo_time_constant_s, config.dead_fraction_s)
        self.jacobian = config.geometry.jacobian
        jac = self.jacobian
        # Constraint rows per step: 4 wheel speeds, 4 wheel changes, 1 yaw rate, 16 polygon sides.
        # Its corners on the body axes: straight along x or y, the robot's commonest and fastest
        # moves, it reaches V_max, not the faces' cos(pi / 16) = 98 % of it (the feedback law's
        # circular limit let it command 2 % more there).
        angles = 2.0 * np.pi * (np.arange(_POLYGON_SIDES) + 0.5) / _POLYGON_SIDES
        polygon = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(_POLYGON_SIDES)])
        eye_n = sp.identity(n, format="csc")
        diff = sp.identity(n, format="csc") - sp.eye(n, k=-1, format="csc")
        blocks = [
            sp.kron(eye_n, sp.csc_matrix(jac)),
            sp.kron(diff, sp.csc_matrix(jac)),
            sp.kron(eye_n, sp.csc_matrix(np.array([[0.0, 0.0, 1.0]]))),
            sp.kron(eye_n, sp.csc_matrix(polygon)),
        ]
        self.constraints = sp.vstack(blocks, format="csc")
        w_max = config.max_wheel_speed_rad_s
        dw_max = config.max_wheel_accel_rad_s2 * dt
        v_max = config.max_linear_speed_m_s * math.cos(math.pi / _POLYGON_SIDES)
        self._upper = np.concatenate(
            [
                np.full(4 * n, w_max),
                np.full(4 * n, dw_max),
                np.full(n, config.max_angular_speed_rad_s),
                np.full(_POLYGON_SIDES * n, v_max),
            ]
        )
        self._lower = np.concatenate([-self._upper[: 9 * n], np.full(_POLYGON_SIDES * n, -np.inf)])
        # The wheel-change rows of the first step hold J c_0 - J c_{-1}: shift by the last one.
        self._first_change = slice(4 * n, 4 * n + 4)
        jtj = jac.T @ jac
        dense_diff = np.eye(n) - np.eye(n, k=-1)
        self._jtj = jtj
        self._input_block = np.kron(np.eye(n), jtj)
        self._rate_block = np.kron(dense_diff.T @ dense_diff, jtj)
        self._input_hessian = (
            config.input_weight * self._input_block + config.rate_weight * self._rate_block
        )
        # The LTI parts of the prediction, per axis: the mean twist over period j as
        # _mean[j] . c + _mean_decay[j] v0 + _mean_prev[j] c_{-1} (c_{-1}: the command before
        # the first decision, which acts for the dead time of period 0), from the recursion of
        # PeriodResponse; the yaw at the start and end of each period.
        r = self.response
        velocity = np.zeros((n + 1, n))  # v_j's dependence on c
        from_v0, from_prev = np.power(r.decay, np.arange(n + 1)), np.zeros(n + 1)
        self._mean = np.zeros((n, n))
        for j in range(n):
            self._mean[j] = r.mean_velocity * velocity[j]
            self._mean[j, j] += r.mean_command
            velocity[j + 1] = r.decay * velocity[j]
            velocity[j + 1, j] += r.gain
            if j > 0:
                self._mean[j, j - 1] += r.mean_prev
                velocity[j + 1, j - 1] += r.prev_gain
            from_prev[j + 1] = r.decay * from_prev[j] + (r.prev_gain if j == 0 else 0.0)
        self._mean_decay = r.mean_velocity * from_v0[:n]
        self._mean_prev = r.mean_velocity * from_prev[:n]
        self._mean_prev[0] += r.mean_prev
        self._yaw_end = dt * np.cumsum(self._mean, axis=0)
        self._yaw_start = np.vstack([np.zeros((1, n)), self._yaw_end[:-1]])
        weights = [config.position_weight_1_m2, config.position_weight_1_m2]
        self._weights = np.tile([*weights, config.yaw_weight_1_rad2], n)
        self._weights[-3:] *= config.terminal_factor
        # Upper triangle of the dense cost, column by column (OSQP's CSC order).
        cols, rows = np.tril_indices(3 * n)
        self._triu_rows, self._triu_cols = rows, cols
        self.pattern = sp.csc_matrix((np.ones(rows.size), (rows, cols)), shape=(3 * n, 3 * n))

    def bounds(self, last_command: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Lower and upper bounds of the constraint rows given the last command sent."""
        lower, upper = self._lower.copy(), self._upper.copy()
        shift = self.jacobian @ last_command
        lower[self._first_change] += shift
        upper[self._first_change] += shift
        return lower, upper

    def cost(
        self,
        start: FloatArray,
        reference: FloatArray,
        reference_twist: FloatArray,
        last_command: FloatArray,
        disturbance: FloatArray | None = None,
        *,
        last_reference_twist: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The QP's cost ``1/2 c' P c + q' c`` and the affine prediction of the poses.

        Args:
            start: State when the first decision takes effect ``(x, y, yaw, vx, vy, wz)``.
            reference: Reference poses at the end of each period, shape (N + 1, 3) with row 0
                the reference at the start (yaw unwrapped, near ``start``'s).
            reference_twist: The body twist that moves the reference along its arc over each
                period, shape (N, 3).
            last_command: The command sent before the first decision (it acts for the dead
                time of the first period).
            disturbance: Estimated world-frame velocity the model misses ``(x, y, yaw)`` per
                second, taken as constant over the horizon (None: none).
            last_reference_twist: The reference's twist over the period ``last_command`` was
                planned for (None: ``reference_twist[0]``, as at a start from rest).

        Returns:
            ``P`` (dense, symmetric), ``q``, and ``Gamma``, ``offset`` with the predicted poses
            ``(N * 3,) = Gamma c + offset``.
        """
        c = self.config
        dt, n = c.period_s, c.horizon_steps
        x0 = np.asarray(start, dtype=np.float64)
        v0 = x0[3:]
        # Mean twist over period j: M c (per axis) + decay_j v0; yaw at the start of period j:
        # yaw0 + (yaw_start c_z) + yaw_start_offset_j. Both are LTI and precomputed.
        mean_offset = np.outer(self._mean_decay, v0) + np.outer(self._mean_prev, last_command)
        yaw_start_offset = x0[2] + dt * np.concatenate([[0.0], np.cumsum(mean_offset[:-1, 2])])
        yaw_nom = reference[:-1, 2]
        half = 0.5 * np.diff(reference[:, 2])
        small = np.abs(half) < 1e-9
        sinc = np.where(small, 1.0 - half * half / 6.0, np.sin(half) / np.where(small, 1.0, half))
        mid = yaw_nom + half
        cm, sm = np.cos(mid) * sinc * dt, np.sin(mid) * sinc * dt
        rot = np.stack([np.stack([cm, -sm], axis=-1), np.stack([sm, cm], axis=-1)], axis=1)
        # d(rot)/d(yaw) applied to the nominal twist: the yaw sensitivity of the displacement.
        v_nom = reference_twist[:, :2]
        tilt = np.column_stack(
            [-sm * v_nom[:, 0] - cm * v_nom[:, 1], cm * v_nom[:, 0] - sm * v_nom[:, 1]]
        )
        # Displacement of period i as a function of c: (N, 2, N, 3).
        step = np.zeros((n, 2, n, 3))
        step[:, :, :, :2] = np.einsum("iab,il->ialb", rot, self._mean)
        step[:, :, :, 2] = np.einsum("ia,il->ial", tilt, self._yaw_start)
        step_offset = np.einsum("iab,ib->ia", rot, mean_offset[:, :2])
        step_offset += tilt * (yaw_start_offset - yaw_nom)[:, None]
        gamma = np.zeros((n, 3, n, 3))
        gamma[:, :2] = np.cumsum(step, axis=0)
        gamma[:, 2, :, 2] = self._yaw_end
        offset = np.empty((n, 3))
        offset[:, :2] = x0[:2] + np.cumsum(step_offset, axis=0)
        offset[:, 2] = yaw_start_offset + dt * mean_offset[:, 2]
        if disturbance is not None:
            offset += dt * np.arange(1.0, n + 1.0)[:, None] * disturbance
        pose_gamma = gamma.reshape(3 * n, 3 * n)
        pose_offset = offset.reshape(3 * n)
        weighted = pose_gamma.T * self._weights
        hessian = weighted @ pose_gamma + self._input_hessian
        gradient = weighted @ (pose_offset - reference[1:].reshape(-1))
        # Input terms in wheel space, on the correction d_j = c_j - c_ref,j (the command's
        # deviation from the reference's twist): r |J d_j|^2 + s |J (d_j - d_{j-1})|^2. The rate
        # term weighs how fast the correction changes, not the reference's own accelerations,
        # which it would otherwise resist (the wheel-acceleration limit still binds them).
        ref = reference_twist.reshape(-1)
        before = reference_twist[0] if last_reference_twist is None else last_reference_twist
        gradient -= c.input_weight * (self._input_block @ ref)
        gradient -= c.rate_weight * (self._rate_block @ ref)
        gradient[:3] -= c.rate_weight * (self._jtj @ (last_command - before))
        return 2.0 * hessian, 2.0 * gradient, pose_gamma, pose_offset

    def upper_values(self, hessian: FloatArray) -> FloatArray:
        """The upper triangle of a dense cost matrix in the order of :attr:`pattern`."""
        return hessian[self._triu_rows, self._triu_cols]


def reference_window(
    trajectory: Trajectory, start_s: float, config: MpcConfig, near_yaw_rad: float
) -> tuple[FloatArray, FloatArray]:
    """Reference poses over the horizon and the body twists that follow them exactly.

    Args:
        trajectory: The reference.
        start_s: Trajectory time when the first decision takes effect, s.
        config: The horizon and period.
        near_yaw_rad: The yaw the window's yaws are unwrapped near (the robot's), rad.

    Returns:
        Poses at ``start_s + j dt`` for j = 0..N, shape (N + 1, 3), yaw unwrapped; and the body
        twist held over each period that moves the reference along its arc, shape (N, 3).
    """
    dt, n = config.period_s, config.horizon_steps
    poses = trajectory.sample(start_s + dt * np.arange(n + 1)).pose.copy()
    yaw = np.unwrap(poses[:, 2])
    yaw += 2.0 * np.pi * np.round((near_yaw_rad - yaw[0]) / (2.0 * np.pi))
    poses[:, 2] = yaw
    delta = np.diff(poses, axis=0)
    half = 0.5 * delta[:, 2]
    small = np.abs(half) < 1e-9
    sinc = np.where(small, 1.0 - half * half / 6.0, np.sin(half) / np.where(small, 1.0, half))
    mid = poses[:-1, 2] + half
    cm, sm = np.cos(mid), np.sin(mid)
    # Inverse of p += dt sinc R(mid) v: v = R(mid)^T dp / (dt sinc).
    vx = (cm * delta[:, 0] + sm * delta[:, 1]) / (dt * sinc)
    vy = (-sm * delta[:, 0] + cm * delta[:, 1]) / (dt * sinc)
    return poses, np.column_stack([vx, vy, delta[:, 2] / dt])


class MpcController:
    """The model-predictive tracker: call :meth:`solve` once per control period.

    Args:
        trajectory: The reference; time 0 is its start.
        config: Model, horizon, weights, limits.
    """

    def __init__(self, trajectory: Trajectory, config: MpcConfig | None = None) -> None:
        self.trajectory = trajectory
        self.config = config if config is not None else MpcConfig()
        # The QP's dense products are small: BLAS threads would only contend for the core (on a
        # loaded 2-core machine they made a 50-step horizon 8x slower). Process-wide, once.
        threadpool_limits(limits=1, user_api="blas")
        self.model = QpModel(self.config)
        c = self.config
        n = 3 * c.horizon_steps
        self._solver = osqp.OSQP()
        lower, upper = self.model.bounds(np.zeros(3))
        settings: dict[str, object] = {
            "verbose": False,
            "warm_starting": True,
            "polishing": False,
            "eps_abs": 1e-5,
            "eps_rel": 1e-5,
            "max_iter": c.max_iterations,
            # A fixed interval: the default (0) times the set-up, which is not deterministic.
            "adaptive_rho_interval": 25,
            "check_termination": 5,
        }
        if c.time_limit_s > 0.0:
            settings["time_limit"] = c.time_limit_s
        self._solver.setup(
            self.model.pattern, np.zeros(n), self.model.constraints, lower, upper, **settings
        )
        self._last = np.zeros(3)
        self._velocity = np.zeros(3)  # the model's estimate of the twist the wheels deliver
        # The last latency_steps + 1 commands sent, oldest first (zeros: at rest): the oldest acts
        # this period, after the dead time, behind the one before it; the rest are in flight.
        self._history: deque[FloatArray] = self._rest_history()
        self._previous: FloatArray | None = None
        self._last_reference: FloatArray | None = None  # the reference twist of the last solve
        self._disturbance = np.zeros(3)
        self._measured: FloatArray | None = None  # the pose of the last solve
        self._expected: FloatArray | None = None  # the pose expected at the next solve

    def reset(self) -> None:
        """Forget the commands in flight and the warm start (the robot is taken to be at rest)."""
        self._last = np.zeros(3)
        self._velocity = np.zeros(3)
        self._history = self._rest_history()
        self._previous = None
        self._last_reference = None
        self._disturbance = np.zeros(3)
        self._measured = None
        self._expected = None

    def _rest_history(self) -> deque[FloatArray]:
        return deque(np.zeros(3) for _ in range(self.config.latency_steps + 2))

    @property
    def disturbance(self) -> FloatArray:
        """The estimated world-frame velocity the model misses, ``(x, y, yaw)`` per second."""
        return self._disturbance.copy()

    def _learn(self, pose: Pose2D) -> None:
        """Update the disturbance estimate from the error of the last one-period prediction."""
        measured = np.array([pose.x, pose.y, pose.yaw], dtype=np.float64)
        if self._expected is not None and self.config.disturbance_gain > 0.0:
            error = measured - self._expected
            error[2] = math.remainder(float(error[2]), 2.0 * math.pi)
            self._disturbance += self.config.disturbance_gain * error / self.config.period_s
        self._measured = measured
        self._expected = None

    @property
    def last_twist(self) -> FloatArray:
        """The last command, ``(vx, vy, wz)``."""
        return self._last.copy()

    def start_state(self, pose: Pose2D) -> FloatArray:
        """The state when the next decision takes effect: the pose moved by the commands in flight.

        The commands sent in the last ``latency_steps`` periods act before the new one does.
        """
        dt = self.config.period_s
        x = np.array([pose.x, pose.y, pose.yaw], dtype=np.float64)
        v = self._velocity.copy()
        # The periods until the new command acts: each in-flight command behind the one before.
        for prev, command in itertools.pairwise(list(self._history)[1:]):  # none without latency
            v, mean = self.model.response.step(v, prev, command)
            x = x + arc_displacement(mean * dt, float(x[2]))
        return np.concatenate([x, v])

    def solve(self, t_s: float, pose: Pose2D) -> MpcStep:
        """The command for the period starting at trajectory time ``t_s``, from ``pose``.

        Args:
            t_s: Trajectory time of the pose (and of this command), s.
            pose: Measured pose in the trajectory's frame.

        Returns:
            The solve; when ``solved`` is False nothing is recorded (call :meth:`record` with
            the command actually sent).
        """
        c = self.config
        n = c.horizon_steps
        start = self.start_state(pose)
        effect_s = t_s + c.latency_steps * c.period_s
        reference, reference_twist = reference_window(self.trajectory, effect_s, c, start[2])
        before = self._last  # the command sent before this one: rate cost, wheel-change limits
        self._learn(pose)
        hessian, gradient, gamma, offset = self.model.cost(
            start,
            reference,
            reference_twist,
            before,
            self._disturbance,
            last_reference_twist=self._last_reference,
        )
        self._last_reference = reference_twist[0].copy()  # what this step's command answers
        lower, upper = self.model.bounds(before)
        self._solver.update(Px=self.model.upper_values(hessian), q=gradient, l=lower, u=upper)
        if self._previous is not None:
            shifted = np.concatenate([self._previous[3:], self._previous[-3:]])
            self._solver.warm_start(x=shifted)
        result = self._solver.solve(raise_error=False)
        status_val = int(result.info.status_val)
        solved = status_val in _SOLVED and result.x is not None and np.all(np.isfinite(result.x))
        x = np.asarray(result.x, dtype=np.float64) if solved else np.zeros(3 * n)
        if solved:
            # Polishing solves the active set exactly; clip the round-off at the bounds.
            x = self._within_limits(x, before)
            self._previous = x
        else:
            self._previous = None
        predicted = (gamma @ x + offset).reshape(n, 3)
        return MpcStep(
            x[:3].copy(), bool(solved), str(result.info.status), int(result.info.iter),
            predicted, reference[1:], x,
        )  # fmt: skip

    def record(self, twist: FloatArray) -> None:
        """Note the command actually sent this period (the solve's, or a fallback's)."""
        command = np.asarray(twist, dtype=np.float64).copy()
        dt = self.config.period_s
        self._history.append(command)
        self._history.popleft()
        # This period: the oldest command acts after the one before it (rest at the start).
        self._velocity, mean = self.model.response.step(
            self._velocity, self._history[0], self._history[1]
        )
        if self._measured is not None:
            # The pose expected at the next solve: moved by the command acting this period.
            moved = self._measured + arc_displacement(mean * dt, float(self._measured[2]))
            self._expected = moved + dt * self._disturbance
            self._measured = None
        self._last = command

    def _within_limits(self, x: FloatArray, before: FloatArray) -> FloatArray:
        """Scale the first command back into the wheel limits (OSQP's round-off at a bound only).

        Only the first command is sent; the rest of the plan is the next warm start.
        """
        c = self.config
        jac = self.model.jacobian
        out = x.copy()
        first = out[:3]
        peak = float(np.max(np.abs(jac @ first)))
        if peak > c.max_wheel_speed_rad_s:
            first *= c.max_wheel_speed_rad_s / peak
        change = float(np.max(np.abs(jac @ (first - before))))
        limit = c.max_wheel_accel_rad_s2 * c.period_s
        if change > limit:
            first[:] = before + (first - before) * (limit / change)
        return out
