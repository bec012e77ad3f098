"""Teleoperation of a holonomic base: keys and joystick axes to a twist within the robot's limits.

Pure (no rclpy): :class:`KeyTeleop` turns key presses into a body twist, :func:`joy_twist` a
``sensor_msgs/Joy`` reading; ``mecanum_bringup.teleop_node`` is the thin ROS node around them.

Keys (the layout of teleop_twist_keyboard, holonomic: the letters around ``k`` point where the
robot goes, seen from above with the front up)::

    u  i  o      forward-left   forward   forward-right
    j  k  l      strafe left    stop      strafe right
    m  ,  .      back-left      back      back-right
    q  e         turn left (counter-clockwise), turn right
    + / -        all speeds up / down by 10 % of the limit
    space, k     stop

A key's motion lasts ``key_timeout_s`` after its last press: holding a key (the terminal's
auto-repeat) keeps the robot moving, releasing it stops the robot. The speeds are fractions of the
limits and the twist is scaled as a whole to the wheel-speed limit of the robot, so a diagonal
keeps its direction.

Joystick (``sensor_msgs/Joy``, standard gamepad mapping of the ROS ``joy`` driver): left stick up
= forward (axis 1), left stick left = strafe left (axis 0), right stick left = turn left
(axis 3); the dead-man button (button 4, the left shoulder button) must be held, else the twist is
zero. Full deflection = the limits.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from mecanum_bringup.errors import BringupError
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.params import ParamSpec, ParamValue

# Key -> (forward, left, counter-clockwise) unit direction.
MOTION_KEYS: dict[str, tuple[float, float, float]] = {
    "i": (1.0, 0.0, 0.0),
    ",": (-1.0, 0.0, 0.0),
    "j": (0.0, 1.0, 0.0),
    "l": (0.0, -1.0, 0.0),
    "u": (1.0, 1.0, 0.0),
    "o": (1.0, -1.0, 0.0),
    "m": (-1.0, 1.0, 0.0),
    ".": (-1.0, -1.0, 0.0),
    "q": (0.0, 0.0, 1.0),
    "e": (0.0, 0.0, -1.0),
}
MOTION_NAMES = {
    "i": "forward",
    ",": "back",
    "j": "strafe left",
    "l": "strafe right",
    "u": "forward-left",
    "o": "forward-right",
    "m": "back-left",
    ".": "back-right",
    "q": "turn left",
    "e": "turn right",
}
STOP_KEYS = (" ", "k")
FASTER_KEYS = ("+", "=")
SLOWER_KEYS = ("-", "_")
SPEED_STEP = 0.1
"""Change of the speed fraction per ``+``/``-``."""
MIN_SPEED_FRACTION = 0.1

HELP = """\
keys (hold a key to keep moving; release it and the robot stops):
    u  i  o      forward-left   forward   forward-right
    j  k  l      strafe left    stop      strafe right
    m  ,  .      back-left      back      back-right
    q  e         turn left (counter-clockwise), turn right
    + / -        all speeds up / down by 10 % of the limit
    space, k     stop; Ctrl-C quits
"""

TELEOP_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("config_file", "", "robot YAML (empty: the default robot) for the wheel limits"),
    ParamSpec("stamped", False, "publish geometry_msgs/TwistStamped instead of Twist"),
    ParamSpec("frame_id", "base_link", "frame of the TwistStamped header"),
    ParamSpec(
        "max_linear_speed",
        0.0,
        "linear speed at full speed, m/s (0: robot.yaml's limit)",
        0.0,
        10.0,
    ),
    ParamSpec(
        "max_angular_speed",
        0.0,
        "turn rate at full speed, rad/s (0: robot.yaml's limit)",
        0.0,
        50.0,
    ),
    ParamSpec("speed", 0.5, "starting speed, fraction of the limits", MIN_SPEED_FRACTION, 1.0),
    ParamSpec(
        "key_timeout", 0.5, "a key's motion lasts this long after its last press, s", 0.05, 10.0
    ),
    ParamSpec(
        "deadman_timeout",
        1.0,
        "no word from the terminal (lost, hung) for this long: stop the robot and exit, s",
        0.1,
        60.0,
    ),
    ParamSpec("rate", 20.0, "publishing rate while moving, Hz", 1.0, 200.0),
    ParamSpec("keyboard", True, "read keys from the terminal (false: joystick only)"),
    ParamSpec("joy_axis_x", 1, "Joy axis for forward (+) / back", 0, 32),
    ParamSpec("joy_axis_y", 0, "Joy axis for strafe left (+) / right", 0, 32),
    ParamSpec("joy_axis_yaw", 3, "Joy axis for turn left (+) / right", 0, 32),
    ParamSpec("joy_deadman_button", 4, "Joy button that must be held to move", 0, 64),
    ParamSpec("joy_timeout", 0.5, "a Joy message older than this stops the robot, s", 0.05, 10.0),
)


class TeleopError(BringupError, ValueError):
    """A teleoperation setting cannot be used."""


@dataclass(frozen=True)
class JoyMapping:
    """Which ``sensor_msgs/Joy`` axes and button drive the robot (standard gamepad mapping)."""

    axis_x: int = 1
    axis_y: int = 0
    axis_yaw: int = 3
    deadman_button: int = 4


@dataclass(frozen=True)
class TeleopSettings:
    """The node's parameters, typed (see :data:`TELEOP_PARAMS` for their meaning and units)."""

    config_file: str
    stamped: bool
    frame_id: str
    max_linear_speed_m_s: float
    max_angular_speed_rad_s: float
    speed_fraction: float
    key_timeout_s: float
    deadman_timeout_s: float
    rate_hz: float
    keyboard: bool
    joy_mapping: JoyMapping
    joy_timeout_s: float


def settings_from_params(p: Mapping[str, ParamValue]) -> TeleopSettings:
    """Typed settings from the validated parameter values of :data:`TELEOP_PARAMS`."""

    def number(name: str) -> float:
        value = p[name]
        if isinstance(value, bool) or not isinstance(value, int | float):
            msg = f"parameter '{name}' = {value!r}: not a number"
            raise TeleopError(msg)
        return float(value)

    return TeleopSettings(
        config_file=str(p["config_file"]),
        stamped=bool(p["stamped"]),
        frame_id=str(p["frame_id"]),
        max_linear_speed_m_s=number("max_linear_speed"),
        max_angular_speed_rad_s=number("max_angular_speed"),
        speed_fraction=number("speed"),
        key_timeout_s=number("key_timeout"),
        deadman_timeout_s=number("deadman_timeout"),
        rate_hz=number("rate"),
        keyboard=bool(p["keyboard"]),
        joy_mapping=JoyMapping(
            int(number("joy_axis_x")),
            int(number("joy_axis_y")),
            int(number("joy_axis_yaw")),
            int(number("joy_deadman_button")),
        ),
        joy_timeout_s=number("joy_timeout"),
    )


def limits_for(
    robot_linear_m_s: float,
    robot_angular_rad_s: float,
    wheel_rad_s: float,
    geometry: MecanumGeometry,
    *,
    linear_m_s: float = 0.0,
    angular_rad_s: float = 0.0,
) -> TeleopLimits:
    """The teleop's limits: the robot's (``limits:`` of robot.yaml), lowered by the parameters.

    Args:
        robot_linear_m_s: The robot's ``max_linear_speed_m_s``.
        robot_angular_rad_s: The robot's ``max_angular_speed_rad_s``.
        wheel_rad_s: The servos' usable wheel speed, rad/s.
        geometry: The robot's wheel geometry.
        linear_m_s: The ``max_linear_speed`` parameter; 0 = the robot's limit; more than the
            robot's limit is refused.
        angular_rad_s: The ``max_angular_speed`` parameter, likewise.

    Raises:
        TeleopError: A parameter above the robot's limit.
    """
    for name, asked, allowed in (
        ("max_linear_speed", linear_m_s, robot_linear_m_s),
        ("max_angular_speed", angular_rad_s, robot_angular_rad_s),
    ):
        if asked > allowed:
            msg = f"parameter '{name}' = {asked:g} exceeds the robot's limit {allowed:g}"
            raise TeleopError(msg)
    return TeleopLimits(
        linear_m_s or robot_linear_m_s, angular_rad_s or robot_angular_rad_s, wheel_rad_s, geometry
    )


@dataclass(frozen=True)
class TeleopLimits:
    """What the robot allows.

    Attributes:
        max_linear_speed_m_s: |(vx, vy)| at full speed, m/s.
        max_angular_speed_rad_s: |wz| at full speed, rad/s.
        max_wheel_speed_rad_s: The servos' usable speed, rad/s (from the robot YAML).
        geometry: The robot's wheel geometry (from its URDF).
    """

    max_linear_speed_m_s: float
    max_angular_speed_rad_s: float
    max_wheel_speed_rad_s: float
    geometry: MecanumGeometry

    def clamp(self, twist: Sequence[float]) -> tuple[float, float, float]:
        """Scale ``(vx, vy, wz)`` as a whole into every limit (direction kept)."""
        limited = self.geometry.limit_twist(
            np.asarray(twist, dtype=float),
            max_wheel_speed=self.max_wheel_speed_rad_s,
            max_linear_speed=self.max_linear_speed_m_s,
            max_angular_speed=self.max_angular_speed_rad_s,
        )
        return (float(limited[0]), float(limited[1]), float(limited[2]))


ZERO = (0.0, 0.0, 0.0)


class KeyTeleop:
    """Key presses -> body twist, with the key-release time-out.

    Args:
        limits: The robot's limits.
        speed_fraction: Starting speed, fraction of the limits (0.1 to 1).
        key_timeout_s: A key's motion lasts this long after its last press, s.
    """

    def __init__(
        self, limits: TeleopLimits, *, speed_fraction: float = 0.5, key_timeout_s: float = 0.5
    ) -> None:
        if not MIN_SPEED_FRACTION <= speed_fraction <= 1.0:
            msg = f"speed fraction must be in [{MIN_SPEED_FRACTION}, 1], got {speed_fraction!r}"
            raise TeleopError(msg)
        if not (math.isfinite(key_timeout_s) and key_timeout_s > 0.0):
            msg = f"key_timeout must be > 0 s, got {key_timeout_s!r}"
            raise TeleopError(msg)
        self.limits = limits
        self.speed_fraction = speed_fraction
        self.key_timeout_s = key_timeout_s
        self._direction = ZERO
        self._motion = "stopped"
        self._pressed_s = -math.inf

    def press(self, key: str, now_s: float) -> str:
        """Take one key press at time ``now_s`` (s, any monotonic clock).

        Returns:
            What the key did, for the status line (``"strafe left"``, ``"speed 60 %"``...), or
            an empty string for a key that means nothing.
        """
        if key in MOTION_KEYS:
            self._direction = MOTION_KEYS[key]
            self._motion = MOTION_NAMES[key]
            self._pressed_s = now_s
            return self._motion
        if key in STOP_KEYS:
            self.stop()
            return "stop"
        if key in FASTER_KEYS or key in SLOWER_KEYS:
            step = SPEED_STEP if key in FASTER_KEYS else -SPEED_STEP
            fraction = round(self.speed_fraction + step, 6)
            self.speed_fraction = min(1.0, max(MIN_SPEED_FRACTION, fraction))
            return f"speed {100 * self.speed_fraction:.0f} %"
        return ""

    def stop(self) -> None:
        """Stop now (space, ``k``, a lost terminal)."""
        self._direction = ZERO
        self._motion = "stopped"
        self._pressed_s = -math.inf

    def motion(self, now_s: float) -> str:
        """The motion under way at ``now_s`` (``"stopped"`` once the key was released)."""
        return self._motion if self._moving(now_s) else "stopped"

    def _moving(self, now_s: float) -> bool:
        return self._direction != ZERO and now_s - self._pressed_s <= self.key_timeout_s

    def twist(self, now_s: float) -> tuple[float, float, float]:
        """The body twist ``(vx m/s, vy m/s, wz rad/s)`` to command at ``now_s``."""
        if not self._moving(now_s):
            return ZERO
        ux, uy, uw = self._direction
        norm = math.hypot(ux, uy)
        # A diagonal goes at the same speed as a straight line, not sqrt(2) faster.
        scale_xy = self.speed_fraction * self.limits.max_linear_speed_m_s / norm if norm else 0.0
        wz = uw * self.speed_fraction * self.limits.max_angular_speed_rad_s
        return self.limits.clamp((ux * scale_xy, uy * scale_xy, wz))


def joy_twist(
    axes: Sequence[float], buttons: Sequence[int], mapping: JoyMapping, limits: TeleopLimits
) -> tuple[float, float, float]:
    """The body twist for one joystick reading: zero unless the dead-man button is held.

    Args:
        axes: ``Joy.axes`` (each -1..1; + = up/left as the ``joy`` driver reports).
        buttons: ``Joy.buttons`` (1 = pressed).
        mapping: Axis and button indices.
        limits: The robot's limits (full deflection = the linear and angular limits).

    Raises:
        TeleopError: The message has too few axes or buttons for the mapping.
    """
    needed_axes = max(mapping.axis_x, mapping.axis_y, mapping.axis_yaw) + 1
    if len(axes) < needed_axes or len(buttons) <= mapping.deadman_button:
        msg = (
            f"Joy message has {len(axes)} axes and {len(buttons)} buttons; the mapping needs "
            f"{needed_axes} axes and button {mapping.deadman_button}"
        )
        raise TeleopError(msg)
    if not buttons[mapping.deadman_button]:
        return ZERO

    def axis(index: int) -> float:
        value = float(axes[index])
        return min(1.0, max(-1.0, value)) if math.isfinite(value) else 0.0

    return limits.clamp(
        (
            axis(mapping.axis_x) * limits.max_linear_speed_m_s,
            axis(mapping.axis_y) * limits.max_linear_speed_m_s,
            axis(mapping.axis_yaw) * limits.max_angular_speed_rad_s,
        )
    )


def status_line(motion: str, twist: Sequence[float], speed_fraction: float) -> str:
    """One line for the terminal: what the robot does and the twist commanded."""
    vx, vy, wz = twist
    return (
        f"{motion:<14} vx {vx:+.3f} m/s  vy {vy:+.3f} m/s  wz {wz:+.3f} rad/s  "
        f"speed {100 * speed_fraction:.0f} %"
    )
