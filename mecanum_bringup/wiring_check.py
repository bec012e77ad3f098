"""The analysis of ``mecanum-bringup check-wiring``: which wheel each servo drives, and how.

Pure (numpy only, no rclpy). The routine (:mod:`mecanum_bringup.wiring_run`) pulses each servo
alone and then drives forward and on the spot; this module turns what the encoders and the IMU
saw into findings.

Principle. A single Mecanum wheel turning forward pushes the body along the least-squares twist
``R/4 (1, s_y, s_w / L)`` of that wheel: in the X arrangement FL ``(+,-,-)``, FR ``(+,+,+)``,
RL ``(+,+,-)``, RR ``(+,-,+)`` for ``(vx, vy, wz)``; a mirrored servo gives the negation. The
start-up acceleration (accelerometer, gravity removed with the IMU's orientation) gives the signs
of ``(vx, vy)``, the gyro the sign of ``wz``; the eight patterns are all distinct, so each servo
maps to one (wheel, sense). In the O arrangement ``vy`` flips and the yaw term becomes
``(lx - ly)`` instead of ``(lx + ly)``: its sign pattern is the X pattern of the wheel at the
other end of the same side, but the yaw per wheel radian is ``(lx + ly) / |lx - ly|`` times
larger, which tells the two apart. The assignment is the best-scoring of all 24 x 16 x 2
wirings; each finding's confidence is the softmax weight of its value against the others.

The routine pulses pairs of servos, the other two held at zero. For each pair one of "same
way" and "opposite ways" is a rigid motion; the other makes the wheels fight, and then the
wheel with the least grip slips while the other three roll. A hypothesis therefore predicts a
fight as one of its four three-wheel motions, not as its least-squares motion: the least-grip
wheel's fights look exactly like the clean pulses of the same robot with that wheel's servo
turned round, and only the clean pulses' exact yaw (a fight lands only near its three-wheel
motion) tells the two apart. Where even that is missing the sense is reported as uncertain.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mecanum_description.wiring import WHEELS, Wiring

FloatArray = NDArray[np.float64]

SIDE = {"FL": 1, "FR": -1, "RL": 1, "RR": -1}
"""+1 for the left wheels (y > 0)."""
FRONT = {"FL": 1, "FR": 1, "RL": -1, "RR": -1}
"""+1 for the front wheels (x > 0)."""

ACCEL_RESPONSE_M_S2 = 0.05
"""A pulse whose start-up acceleration stays below this (and below 3 noise standard errors)
showed none; when no pulse shows one the translations are not observed, m/s^2."""
CONFIDENT = 0.9
"""A finding below this confidence is reported as uncertain, not made."""
SCALE_TOLERANCE = 0.03
"""A wheel radius or ``lx + ly`` further than this from the configuration is a finding."""
ACCEL_FLOOR_M_S2 = 0.05
"""Model uncertainty of a start-up acceleration (the other wheels slip and tug), m/s^2."""
YAW_FLOOR_RAD = 0.004
"""Model uncertainty of a clean pulse's yaw (wheel radii, geometry, gyro), rad."""
YAW_REL = 0.1
"""Relative model uncertainty of a clean pulse's yaw (slip, the radius and lx + ly tolerances)."""
FIGHT_YAW_FLOOR_RAD = 0.01
"""Model uncertainty of a fighting pulse's yaw around its one-wheel-slips outcome, rad."""
FIGHT_YAW_REL = 0.3
"""Relative model uncertainty of a fighting pulse's yaw (the other wheels slip partly)."""
WIRING_KEYS = ("servo_to_wheel", "wheel_sign", "roller_layout")
O_WIRING_CONFIDENCE = 0.5
"""Ceiling of the servo-order and direction confidences when the rollers are found in O."""


@dataclass(frozen=True)
class PulseObservation:
    """What one pulse of one or two servos showed.

    Attributes:
        command: The servo-order command of the pulse in units of the pulse speed (0, +1, -1).
        speed_rad_s: The pulse speed, rad/s.
        duration_s: The forward part's duration, s.
        encoder_rad: The pulsed servos' own encoder changes (servo sense), rad, (4,).
        accel_m_s2: Mean start-up acceleration (x, y) in the body frame, gravity removed, m/s^2.
        accel_noise_m_s2: Standard error of that mean from the rest noise, m/s^2.
        yaw_rad: Gyro-integrated yaw during the forward part, rad.
        yaw_noise_rad: Standard error of that yaw from the gyro's rest noise, rad.
    """

    command: tuple[int, int, int, int]
    speed_rad_s: float
    duration_s: float
    encoder_rad: tuple[float, float, float, float]
    accel_m_s2: tuple[float, float]
    accel_noise_m_s2: float
    yaw_rad: float
    yaw_noise_rad: float


@dataclass(frozen=True)
class MotionObservation:
    """A basic motion with the wiring corrected: forward (radius) or on the spot (lx + ly).

    Attributes:
        wheel_rad: Mean wheel rotation in the motion's sense (encoders), rad.
        imu_value: Forward: the hold speed the accelerometer measured on the way out, m/s; on
            the spot: gyro-integrated yaw, rad.
        imu_value_check: The same from the way back (forward), or the return leg (spot).
        wheel_value: The encoder counterpart: forward, the commanded speed times the radius,
            m/s; on the spot, yaw from the wheels with the configured geometry, rad.
    """

    wheel_rad: float
    imu_value: float
    imu_value_check: float
    wheel_value: float


@dataclass(frozen=True)
class WiringFindings:
    """The verdict of the check (``wiring.json``)."""

    wiring: Wiring
    confidence: dict[str, float]
    radius_scale: float | None
    lx_plus_ly_scale: float | None
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def certain(self) -> bool:
        """True when the wiring findings (order, directions, rollers) reached :data:`CONFIDENT`."""
        return all(self.confidence[k] >= CONFIDENT for k in WIRING_KEYS)

    @property
    def ok(self) -> bool:
        """Wired and built as configured, every finding confident."""
        # A scale not resolved (None) is reported as such, not held against the wiring.
        scales_ok = all(
            s is None or abs(s - 1.0) <= SCALE_TOLERANCE
            for s in (self.radius_scale, self.lx_plus_ly_scale)
        )
        return self.certain and self.wiring.is_nominal and scales_ok

    def to_json(self) -> dict[str, Any]:
        """``wiring.json``: exactly the documented keys."""
        w = self.wiring
        return {
            "ok": self.ok,
            "servo_to_wheel": list(w.servo_to_wheel),
            "wheel_sign": list(w.wheel_sign),
            "roller_layout": w.roller_layout,
            "radius_scale": self.radius_scale,
            "lx_plus_ly_scale": self.lx_plus_ly_scale,
            "confidence": {k: round(v, 4) for k, v in self.confidence.items()},
        }


def jacobian(layout: str, radius_m: float, lx_m: float, ly_m: float) -> FloatArray:
    """Wheel speeds (FL FR RL RR) from the twist for a roller layout, shape (4, 3)."""
    side = np.array([SIDE[w] for w in WHEELS], dtype=np.float64)
    front = np.array([FRONT[w] for w in WHEELS], dtype=np.float64)
    # Wheel w at (px, py) rolls along x; its rollers let the contact slide along their axis,
    # so  R w = vx + k (vy + wz px) - wz py  with k = -side*front (X) or +side*front (O).
    k = -side * front if layout == "X" else side * front
    vy = k
    wz = k * front * lx_m - side * ly_m
    matrix: FloatArray = np.column_stack([np.ones(4), vy, wz]) / radius_m
    return matrix


def pattern(wheel: str, layout: str, lx_m: float, ly_m: float) -> tuple[int, int, int]:
    """Signs of ``(vx, vy, wz)`` of one wheel turning forward alone (least squares)."""
    pinv = np.linalg.pinv(jacobian(layout, 1.0, lx_m, ly_m))
    t = pinv[:, WHEELS.index(wheel)]
    return (int(np.sign(t[0])), int(np.sign(t[1])), int(np.sign(t[2])))


V_REF_M_S = 0.01
"""Predicted speeds below this count as "no translation", m/s."""
RIGID_TOLERANCE = 1e-6
"""Wheel speeds whose off-kinematics part is below this fraction are a rigid motion."""
FIGHT_BLENDS = (0.25, 0.5, 0.75)
"""Where between two one-wheel-slips motions a fight may end (two wheels of similar grip)."""


@dataclass(frozen=True)
class _LayoutModel:
    """The kinematics a hypothesis of one roller layout predicts pulses with."""

    jac: FloatArray  # (4, 3): wheel speeds from twist
    pinv: FloatArray  # (3, 4): least-squares twist from wheel speeds
    slip: FloatArray  # (K, 3, 4): fight outcomes: wheel j slips (0..3), then blends of two

    @classmethod
    def build(cls, layout: str, radius_m: float, lx_m: float, ly_m: float) -> _LayoutModel:
        jac = jacobian(layout, radius_m, lx_m, ly_m)
        vertices = []
        for j in range(4):
            m = np.zeros((3, 4))
            keep = [i for i in range(4) if i != j]
            m[:, keep] = np.linalg.inv(jac[keep])
            vertices.append(m)
        slip = list(vertices)
        for a, b in itertools.combinations(vertices, 2):
            slip += [(1.0 - f) * a + f * b for f in FIGHT_BLENDS]
        return cls(jac, np.asarray(np.linalg.pinv(jac), dtype=np.float64), np.stack(slip))

    def outcomes(self, v: FloatArray) -> tuple[bool, FloatArray]:
        """Whether wheel speeds ``v`` (4,) are a rigid motion, and the twists they may give (K, 3).

        A rigid motion gives its one twist. Otherwise the wheels fight: with Coulomb friction
        the motion that dissipates least lets exactly one wheel slip (the one with the least
        grip, which the check does not know) while the other three roll, so the outcome is one
        of the four three-wheel twists, or between two of them when two wheels have about the
        same grip. Which one the robot picks is its own (its weight distribution), so a fight
        is scored against the closest of them.
        """
        t = self.pinv @ v
        residual = v - self.jac @ t
        if float(residual @ residual) <= RIGID_TOLERANCE * max(float(v @ v), 1e-12):
            return True, t[None, :]
        return False, np.asarray(self.slip @ v, dtype=np.float64)


def _twist_scores(p: PulseObservation, t: FloatArray, *, fight: bool) -> FloatArray:
    """How well each twist ``t[k]`` (vx, vy, wz) explains one pulse, shape (K,) from (K, 3).

    Log-likelihood-like, higher = better. The start-up acceleration is compared in direction
    only (its size depends on how fast the servos and the tyres take up the speed); the gyro
    yaw in sign and size.
    """
    sa = max(p.accel_noise_m_s2, ACCEL_FLOOR_M_S2)
    speed = np.hypot(t[:, 0], t[:, 1])
    moving = speed > 1e-9
    d = t[:, :2] / np.where(moving, speed, 1.0)[:, None]
    ax, ay = p.accel_m_s2[0] / sa, p.accel_m_s2[1] / sa
    gain = np.where(moving, speed / (speed + V_REF_M_S), 0.0)
    # Acceleration along the predicted direction explains, across it is unexplained.
    score = gain * ((ax * d[:, 0] + ay * d[:, 1]) - 0.5 * np.abs(ax * d[:, 1] - ay * d[:, 0]))
    yaw_pred = t[:, 2] * p.duration_s
    floor, rel = (FIGHT_YAW_FLOOR_RAD, FIGHT_YAW_REL) if fight else (YAW_FLOOR_RAD, YAW_REL)
    # The size matters as much as the sign: O rollers turn the body (lx + ly) / |lx - ly| times
    # more per wheel radian than X rollers, and a clean pulse turns exactly as predicted.
    sy = np.hypot(max(floor, p.yaw_noise_rad), rel * yaw_pred)
    return np.asarray(score - 0.5 * ((p.yaw_rad - yaw_pred) / sy) ** 2, dtype=np.float64)


def _hypothesis_score(
    pulses: Sequence[PulseObservation], physical: FloatArray, model: _LayoutModel
) -> float:
    """How well one wiring hypothesis explains the pulses (log-likelihood-like).

    ``physical[k]``: the wheel-order speeds pulse k gives under the hypothesis. A pulse the
    hypothesis calls rigid must show exactly that motion; one it calls a fight must show one
    of the fight's one-wheel-slips outcomes or between two (:meth:`_LayoutModel.outcomes`),
    with a looser yaw.

    Why fights are modelled, not ignored or given the least-squares motion: the wheel with the
    least grip loses every fight it is in, and the motion is then exactly what the clean pulse
    of the same pair would give with that wheel's sense flipped. Scoring a fight as "should
    move by least squares" then prefers the flipped sense (issue 18: one X miswiring named with
    a wrong ``wheel_sign`` at confidence 0.95). With fights modelled, such pulses explain both
    senses equally and the sense is decided by what differs: a clean pulse turns exactly as
    the kinematics say, a fight's outcome is only near a three-wheel twist.
    """
    total = 0.0
    for k, p in enumerate(pulses):
        rigid, twists = model.outcomes(physical[k])
        total += float(_twist_scores(p, twists, fight=not rigid).max())
    return total


def _softmax_confidence(totals: dict[Wiring, float], key: Any) -> tuple[Any, float]:
    """Best value of ``key(wiring)`` and its share of the (softmax) weight."""
    best = max(totals.values())
    weights: dict[Any, float] = {}
    for w, s in totals.items():
        k = key(w)
        weights[k] = weights.get(k, 0.0) + math.exp(s - best)
    value = max(weights, key=lambda k: weights[k])
    return value, weights[value] / sum(weights.values())


def assign_wiring(
    pulses: Sequence[PulseObservation], *, radius_m: float, lx_m: float, ly_m: float
) -> tuple[Wiring, dict[str, float], tuple[str, ...]]:
    """The wiring that best explains the pulses, with per-finding confidences.

    Raises:
        ValueError: No pulses.
    """
    if not pulses:
        msg = "need pulses to analyse"
        raise ValueError(msg)
    notes: list[str] = []
    moved = np.zeros(4)
    for p in pulses:
        moved = np.maximum(moved, np.abs(np.array(p.encoder_rad)))
    dead = [i for i in range(4) if moved[i] < 0.2]
    for i in dead:
        notes.append(f"servo {i} ({WHEELS[i]}) barely turned: check its power and torque")
    commands = np.array([p.command for p in pulses], dtype=np.float64)
    speeds = np.array([p.speed_rad_s for p in pulses])
    totals: dict[Wiring, float] = {}
    for layout in ("X", "O"):
        model = _LayoutModel.build(layout, radius_m, lx_m, ly_m)
        for perm in itertools.permutations(range(4)):
            for signs in itertools.product((1, -1), repeat=4):
                physical = np.zeros_like(commands)
                physical[:, list(perm)] = commands * np.array(signs) * speeds[:, None]
                w = Wiring(
                    (WHEELS[perm[0]], WHEELS[perm[1]], WHEELS[perm[2]], WHEELS[perm[3]]),
                    (signs[0], signs[1], signs[2], signs[3]),
                    layout,
                )
                totals[w] = _hypothesis_score(pulses, physical, model)
    best = max(totals, key=lambda w: totals[w])
    confidence = {
        "servo_to_wheel": _softmax_confidence(totals, lambda w: w.servo_to_wheel)[1],
        "wheel_sign": _softmax_confidence(totals, lambda w: w.wheel_sign)[1],
        "roller_layout": _softmax_confidence(totals, lambda w: w.roller_layout)[1],
    }
    if dead:
        confidence = {k: 0.0 for k in confidence}
    if not any(
        math.hypot(*p.accel_m_s2) > max(ACCEL_RESPONSE_M_S2, 3.0 * p.accel_noise_m_s2)
        for p in pulses
    ):
        # Without the translations only the yaws are left, and they cannot tell a wheel from
        # its mirror image: nothing is claimed (e.g. an emulator whose IMU has no accelerometer).
        confidence = {k: 0.0 for k in confidence}
        notes.append(
            "no pulse showed a start-up acceleration on the accelerometer: the directions the "
            "wheels push are not observed, so the servo order, directions and rollers are not "
            "determined (is the IMU working and the robot on the floor, not on blocks?)"
        )
    if best.roller_layout == "O" and confidence["roller_layout"] >= CONFIDENT:
        # With O rollers (lever |lx - ly|) the pulses that tell servos apart barely turn the
        # robot; in simulation the best fit is then often wrong: never report it as found.
        confidence["servo_to_wheel"] = min(confidence["servo_to_wheel"], O_WIRING_CONFIDENCE)
        confidence["wheel_sign"] = min(confidence["wheel_sign"], O_WIRING_CONFIDENCE)
        notes.append(
            "with O rollers the servo order and directions are not determined: swap the "
            "wheels FL<->FR and RL<->RR, then run the check again"
        )
    return best, confidence, tuple(notes)


def scale_finding(
    imu_value: float, imu_check: float, wheel_value: float, *, noise: float
) -> tuple[float, float]:
    """Scale (IMU over wheels) and its confidence of being within 1 % (two estimates agree)."""
    if abs(wheel_value) < 1e-9:
        return 1.0, 0.0
    a, b = imu_value / wheel_value, imu_check / wheel_value
    scale = 0.5 * (a + b)
    spread = abs(a - b) / 2.0 + noise
    # Confidence: how well the estimate resolves the 3 % threshold.
    margin = SCALE_TOLERANCE / max(spread, 1e-9)
    return scale, float(math.erf(margin / math.sqrt(2.0)))


def analyse(
    pulses: Sequence[PulseObservation],
    forward: MotionObservation | None,
    spot: MotionObservation | None,
    *,
    radius_m: float,
    lx_m: float,
    ly_m: float,
    gyro_scale_std: float = 0.01,
) -> WiringFindings:
    """All findings from the routine's observations."""
    wiring, confidence, notes = assign_wiring(pulses, radius_m=radius_m, lx_m=lx_m, ly_m=ly_m)
    radius_scale: float | None = None
    lsum_scale: float | None = None
    conf_r = conf_l = 0.0
    if forward is not None:
        radius_scale, conf_r = scale_finding(
            forward.imu_value, forward.imu_value_check, forward.wheel_value, noise=0.01
        )
    if spot is not None:
        yaw_ratio, conf_yaw = scale_finding(
            spot.imu_value, spot.imu_value_check, spot.wheel_value, noise=gyro_scale_std
        )
        # Gyro yaw over wheel yaw = radius scale / (lx + ly) scale.
        radius_found = radius_scale is not None and conf_r >= CONFIDENT
        r = radius_scale if radius_scale is not None and radius_found else 1.0
        lsum_scale = r / yaw_ratio
        conf_l = min(conf_yaw, conf_r) if radius_found else conf_yaw
        if not radius_found:
            notes += (
                "lx + ly: from gyro yaw over wheel yaw, which measures radius / (lx + ly); "
                "the configured radius is assumed",
            )
    confidence["radius_scale"] = conf_r
    confidence["lx_plus_ly_scale"] = conf_l
    if conf_r < CONFIDENT:
        notes += (
            "wheel radius: the accelerometer's speed over the wheels' does not resolve 3 % here "
            f"(confidence {conf_r:.2f}); measure it with a tape (10 wheel turns)",
        )
        radius_scale = None
    if conf_l < CONFIDENT:
        notes += (f"lx + ly: not resolved to 3 % (confidence {conf_l:.2f})",)
        lsum_scale = None
    return WiringFindings(wiring, confidence, radius_scale, lsum_scale, tuple(notes))


def _found_a_fault(findings: WiringFindings) -> bool:
    """True when a confident finding differs from the configuration (a fix is printed)."""
    w, nominal = findings.wiring.to_dict(), Wiring().to_dict()
    wiring_fault = any(
        w[k] != nominal[k] and findings.confidence.get(k, 0.0) >= CONFIDENT for k in WIRING_KEYS
    )
    return wiring_fault or any(
        s is not None and abs(s - 1.0) > SCALE_TOLERANCE
        for s in (findings.radius_scale, findings.lx_plus_ly_scale)
    )


def _final_line(findings: WiringFindings) -> str:
    if findings.ok:
        return "verdict: OK"
    if not findings.certain and not _found_a_fault(findings):
        return "verdict: NOT DETERMINED (the findings above are uncertain; nothing to fix yet)"
    return "verdict: NOT OK (see the fixes above)"


def verdict(findings: WiringFindings, joint_names: Sequence[str]) -> list[str]:
    """The printed verdict: one line per finding, with the exact fix."""
    w, c = findings.wiring, findings.confidence
    lines: list[str] = []

    def sure(key: str) -> bool:
        return c.get(key, 0.0) >= CONFIDENT

    if not sure("servo_to_wheel"):
        lines.append(
            f"servo order: UNCERTAIN (confidence {c['servo_to_wheel']:.2f}); best guess "
            f"{list(w.servo_to_wheel)}: repeat the check on a flat, grippy floor"
        )
    elif w.servo_to_wheel == WHEELS:
        lines.append("servo order: as configured")
    else:
        # The joint (servo ID) configured at position i drives wheel servo_to_wheel[i]: the
        # configuration must address that joint as that wheel.
        fixed = [""] * 4
        for i, wheel in enumerate(w.servo_to_wheel):
            fixed[WHEELS.index(wheel)] = joint_names[i]
        moved = ", ".join(
            f"servo {WHEELS[i]} drives {wheel}"
            for i, wheel in enumerate(w.servo_to_wheel)
            if wheel != WHEELS[i]
        )
        lines.append(
            f"servo order: WRONG ({moved}); fix: wheel_joint_names: [{', '.join(fixed)}] "
            "(and the servo IDs in the same order), or re-plug the servo cables"
        )
    if not sure("wheel_sign"):
        lines.append(f"wheel directions: UNCERTAIN (confidence {c['wheel_sign']:.2f})")
    elif all(s > 0 for s in w.wheel_sign):
        lines.append("wheel directions: as configured")
    else:
        rev = [
            WHEELS.index(wh) for wh, s in zip(w.servo_to_wheel, w.wheel_sign, strict=True) if s < 0
        ]
        names = ", ".join(WHEELS[i] for i in rev)
        flip = sum(1 << i for i, sign in enumerate(w.wheel_sign) if sign < 0)
        lines.append(
            f"wheel directions: REVERSED on {names} (after the order fix); fix: XOR the board's "
            f"wheel_direction_mask (register 12) with 0x{flip:02X} (servos "
            f"{', '.join(WHEELS[i] for i, sign in enumerate(w.wheel_sign) if sign < 0)} as "
            "configured), or flip the servos' Drive Mode direction bit"
        )
    if not sure("roller_layout"):
        lines.append(f"rollers: UNCERTAIN (confidence {c['roller_layout']:.2f})")
    elif w.roller_layout == "X":
        lines.append("rollers: X arrangement, as configured")
    else:
        lines.append("rollers: O arrangement; fix: swap the wheels FL<->FR and RL<->RR")
    for key, value in (("radius", findings.radius_scale), ("lx + ly", findings.lx_plus_ly_scale)):
        if value is None:
            continue
        off = abs(value - 1.0) > SCALE_TOLERANCE
        lines.append(
            f"{key}: {value:.3f} x configured"
            + (f" (more than 3 % off): fix: scale it by {value:.3f} in robot.yaml" if off else "")
        )
    lines.extend(findings.notes)
    lines.append(_final_line(findings))
    return lines


__all__ = [
    "CONFIDENT",
    "MotionObservation",
    "PulseObservation",
    "WiringFindings",
    "analyse",
    "assign_wiring",
    "jacobian",
    "pattern",
    "verdict",
]
