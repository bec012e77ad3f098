"""The OpenCR's control table (device ID 200): the contract between ``mecanum_hw`` and the firmware.

All values are little-endian. Each cycle the Pi writes one block (heartbeat + four goal wheel
velocities, :data:`GOAL_BLOCK_ADDRESS`, :data:`GOAL_BLOCK_SIZE` bytes) and reads one block
(everything it polls, :data:`POLL_BLOCK_ADDRESS`, :data:`POLL_BLOCK_SIZE` bytes), decoded here
with one :mod:`struct` call into a :class:`BoardState` in SI units. Wheel values are in the wheel
frame (+ = the wheel rolls the robot forward), order FL, FR, RL, RR; the firmware applies the
servo mounting directions (``wheel_direction_mask``).
"""

from __future__ import annotations

import enum
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_hw.errors import ProtocolError

FloatArray = NDArray[np.float64]
Vector3 = tuple[float, float, float]
Vector4 = tuple[float, float, float, float]

DEVICE_ID = 200
MODEL_NUMBER = 0x4D43
"""What the OpenCR firmware answers to PING and at address 0 ("MC": Mecanum Controller)."""
FIRMWARE_VERSION = 3
"""3: each servo's model and firmware and a stray servo ID (172..184); blocks as in 2."""
OLDEST_FIRMWARE_VERSION = 2
"""The oldest firmware this client drives: 2 (``wheel_state``, status bits 6-7, the poll block
64..171). Version 3 only appended :data:`SERVO_INFO_ADDRESS` onwards, read by doctor alone."""
XL430_MODEL_NUMBER = 1060
"""Model Number of the XL430-W250-T (its control table address 0)."""
XL430_OLDEST_FIRMWARE = 38
"""The XL430 firmware that first has the Bus Watchdog (address 98) the board arms.

ROBOTIS e-manual, X-series control table, Bus Watchdog (98): "Bus Watchdog (98) is available
from firmware v38"."""
STRAY_SERVO_ID_NONE = 0xFF
"""``stray_servo_id`` when no servo answered at an ID other than 1-4."""


class Access(enum.Enum):
    """Who may write a field."""

    READ = "R"
    READ_WRITE = "RW"


@dataclass(frozen=True)
class Field:
    """One control-table entry.

    Attributes:
        name: Field name (the firmware's README and header use the same).
        address: First byte.
        size: Total size in bytes (all elements of an array field).
        access: Read-only or read-write.
        fmt: :mod:`struct` code of one element (``"<"`` implied).
        count: Number of elements (4 for per-wheel arrays).
        unit: Unit and notes.
        min_value: Smallest value the device accepts for a write, or None.
        max_value: Largest value the device accepts for a write, or None.
        default: Value after power-up, or None.
    """

    name: str
    address: int
    size: int
    access: Access
    fmt: str
    count: int = 1
    unit: str = ""
    min_value: int | None = None
    max_value: int | None = None
    default: int | None = None

    @property
    def end(self) -> int:
        """One past the last byte."""
        return self.address + self.size


_R, _RW = Access.READ, Access.READ_WRITE

FIELDS: tuple[Field, ...] = (
    Field("model_number", 0, 2, _R, "H", unit="0x4D43", default=MODEL_NUMBER),
    Field("firmware_version", 2, 1, _R, "B", default=FIRMWARE_VERSION),
    Field("id", 3, 1, _R, "B", default=DEVICE_ID),
    Field("cmd_timeout_ms", 8, 2, _RW, "H", unit="ms", min_value=20, max_value=10000, default=500),
    Field(
        "low_battery_mv", 10, 2, _RW, "H", unit="mV", min_value=6000, max_value=13000, default=10500
    ),
    Field("wheel_direction_mask", 12, 1, _RW, "B", unit="bit i: wheel i reversed", default=0x0A),
    Field("torque_enable", 13, 1, _RW, "B", unit="0/1", min_value=0, max_value=1),
    Field("heartbeat", 16, 4, _RW, "I", unit="counter"),
    Field("goal_velocity", 20, 16, _RW, "i", 4, unit="mrad/s"),
    Field("millis", 64, 4, _R, "I", unit="ms"),
    Field("heartbeat_echo", 68, 4, _R, "I"),
    Field("board_status", 72, 2, _R, "H", unit="bits, see BoardStatus"),
    Field("battery_mv", 74, 2, _R, "H", unit="mV"),
    Field("hw_error_status", 76, 4, _R, "B", 4, unit="servo Hardware Error Status"),
    Field("present_velocity", 80, 16, _R, "i", 4, unit="mrad/s"),
    Field("present_position", 96, 16, _R, "i", 4, unit="mrad"),
    Field("present_load", 112, 8, _R, "h", 4, unit="0.1 % of stall torque"),
    Field("gyro", 120, 12, _R, "f", 3, unit="rad/s"),
    Field("accel", 132, 12, _R, "f", 3, unit="m/s^2"),
    Field("orientation", 144, 16, _R, "f", 4, unit="quaternion w x y z"),
    Field("bad_frame_count", 160, 4, _R, "I"),
    Field("timeout_count", 164, 4, _R, "I"),
    Field("wheel_state", 168, 4, _R, "B", 4, unit="bits, see WheelState"),
    Field("servo_model", 172, 8, _R, "H", 4, unit="servo Model Number, 0 = never answered"),
    Field("servo_firmware", 180, 4, _R, "B", 4, unit="servo Firmware Version"),
    Field(
        "stray_servo_id",
        184,
        1,
        _R,
        "B",
        unit="a servo at an ID not 1-4, 0xFF = none",
        default=STRAY_SERVO_ID_NONE,
    ),
)

FIELD = {f.name: f for f in FIELDS}
"""Fields by name."""

GOAL_BLOCK_ADDRESS = FIELD["heartbeat"].address
GOAL_BLOCK_SIZE = FIELD["goal_velocity"].end - GOAL_BLOCK_ADDRESS
POLL_BLOCK_ADDRESS = FIELD["millis"].address
POLL_BLOCK_SIZE = FIELD["wheel_state"].end - POLL_BLOCK_ADDRESS


def _block_struct(first: str, last: str) -> struct.Struct:
    names = [f.name for f in FIELDS]
    fields = FIELDS[names.index(first) : names.index(last) + 1]
    return struct.Struct("<" + "".join(f"{f.count}{f.fmt}" for f in fields))


SERVO_INFO_ADDRESS = FIELD["servo_model"].address
SERVO_INFO_SIZE = FIELD["stray_servo_id"].end - SERVO_INFO_ADDRESS
GOAL_STRUCT = _block_struct("heartbeat", "goal_velocity")
POLL_STRUCT = _block_struct("millis", "wheel_state")
SERVO_INFO_STRUCT = _block_struct("servo_model", "stray_servo_id")
if (
    GOAL_STRUCT.size != GOAL_BLOCK_SIZE
    or POLL_STRUCT.size != POLL_BLOCK_SIZE
    or SERVO_INFO_STRUCT.size != SERVO_INFO_SIZE
):  # pragma: no cover
    raise AssertionError("the block structs do not cover the blocks: the table has a gap")

_INT32_MAX = 2**31 - 1


class BoardStatus(enum.IntFlag):
    """Bits of ``board_status`` (address 72)."""

    TORQUE_ENABLED = 1 << 0
    CMD_TIMEOUT = 1 << 1
    """No goal within cmd_timeout_ms: the wheels are stopped."""
    LOW_BATTERY = 1 << 2
    """Battery below low_battery_mv (sustained): wheels stopped, torque off."""
    SERVO_HW_ERROR = 1 << 3
    SERVO_COMM_ERROR = 1 << 4
    IMU_ERROR = 1 << 5
    STARTING = 1 << 6
    """The board is still starting (servo port, IMU calibration): wheels held at zero."""
    SERVO_TORQUE_LOST = 1 << 7
    """A servo read back torque off or a fired bus watchdog: torque off on all four (latched)."""


class WheelState(enum.IntFlag):
    """Bits of each wheel's ``wheel_state`` byte (addresses 168..171)."""

    DEAD = 1 << 0
    """The servo did not answer 3 reads in a row (30 ms)."""
    MISSED = 1 << 1
    """The servo did not answer the last read."""
    TORQUE_LOST = 1 << 2
    """Its torque read back off while it should be on (a supply blip); latched."""
    WATCHDOG_FIRED = 1 << 3
    """Its Bus Watchdog read back fired: it refused goals; latched."""
    ALERT = 1 << 4
    """Its last status packet had the alert bit (a hardware error)."""


@dataclass(frozen=True)
class BoardState:
    """Everything the Pi polls each cycle, in SI units.

    The vectors are tuples of floats: at 100 Hz, numpy's per-call cost on four numbers is more
    than all the rest of decoding (``numpy.asarray`` takes them when arithmetic needs it).

    Attributes:
        millis_ms: Board uptime, ms (wraps at 2**32).
        heartbeat_echo: The last heartbeat the board received.
        status: Board status bits.
        battery_v: Battery voltage, V.
        hw_error_status: Each servo's Hardware Error Status byte, FL FR RL RR.
        wheel_velocity_rad_s: Wheel angular velocities, rad/s, wheel frame, FL FR RL RR.
        wheel_position_rad: Wheel angles, rad, continuous, wheel frame, FL FR RL RR.
        wheel_load: Load as a fraction of stall torque (-1..1), FL FR RL RR.
        gyro_rad_s: Angular velocity x, y, z, rad/s, IMU frame.
        accel_m_s2: Linear acceleration x, y, z, m/s^2, IMU frame.
        orientation_wxyz: Orientation quaternion w, x, y, z.
        bad_frame_count: Frames the board has rejected since boot.
        timeout_count: Command time-outs the board has seen since boot.
        wheel_state: Each wheel's :class:`WheelState` bits, FL FR RL RR.
    """

    millis_ms: int
    heartbeat_echo: int
    status: BoardStatus
    battery_v: float
    hw_error_status: tuple[int, int, int, int]
    wheel_velocity_rad_s: Vector4
    wheel_position_rad: Vector4
    wheel_load: Vector4
    gyro_rad_s: Vector3
    accel_m_s2: Vector3
    orientation_wxyz: Vector4
    bad_frame_count: int
    timeout_count: int
    wheel_state: tuple[int, int, int, int] = (0, 0, 0, 0)

    @property
    def dead_wheels(self) -> tuple[int, ...]:
        """Indices (0..3 = FL FR RL RR) of the wheels whose servo does not answer."""
        return tuple(i for i, s in enumerate(self.wheel_state) if s & _DEAD_BIT)


_DEAD_BIT = WheelState.DEAD.value
"""As a plain int: ``int & IntFlag`` builds a flag object, at 100 Hz times four."""


def _frozen(values: Sequence[float], scale: float = 1.0) -> FloatArray:
    array = np.asarray(values, dtype=np.float64) * scale
    array.flags.writeable = False
    return array


def _check_size(data: bytes, size: int, what: str) -> None:
    if len(data) != size:
        msg = f"{what} is {size} bytes, got {len(data)}"
        raise ProtocolError(msg)


def decode_poll_block(data: bytes) -> BoardState:
    """Decode the :data:`POLL_BLOCK_SIZE` bytes read from :data:`POLL_BLOCK_ADDRESS`.

    Raises:
        ProtocolError: ``data`` has the wrong size.
    """
    _check_size(data, POLL_BLOCK_SIZE, "poll block")
    v = POLL_STRUCT.unpack(data)
    m = 1e-3  # mrad/s, mrad, 0.1 % of stall torque; gyro, accel and orientation are SI already
    return BoardState(
        millis_ms=v[0],
        heartbeat_echo=v[1],
        status=BoardStatus(v[2]),
        battery_v=v[3] * 1e-3,
        hw_error_status=(v[4], v[5], v[6], v[7]),
        wheel_velocity_rad_s=(v[8] * m, v[9] * m, v[10] * m, v[11] * m),
        wheel_position_rad=(v[12] * m, v[13] * m, v[14] * m, v[15] * m),
        wheel_load=(v[16] * m, v[17] * m, v[18] * m, v[19] * m),
        gyro_rad_s=(v[20], v[21], v[22]),
        accel_m_s2=(v[23], v[24], v[25]),
        orientation_wxyz=(v[26], v[27], v[28], v[29]),
        bad_frame_count=v[30],
        timeout_count=v[31],
        wheel_state=(v[32], v[33], v[34], v[35]),
    )


@dataclass(frozen=True)
class ServoInfo:
    """Who the four wheel servos are, as the board found them (firmware 3, 172..184).

    Attributes:
        model: Each servo's Model Number, FL FR RL RR; 0 = it never answered at its ID.
        firmware: Each servo's Firmware Version (0 where the model is 0).
        stray_id: An ID other than the wheels' that a servo answered at (a servo set up with
            the wrong ID), or None.
    """

    model: tuple[int, int, int, int]
    firmware: tuple[int, int, int, int]
    stray_id: int | None


def decode_servo_info(data: bytes) -> ServoInfo:
    """Decode the :data:`SERVO_INFO_SIZE` bytes read from :data:`SERVO_INFO_ADDRESS`.

    Raises:
        ProtocolError: ``data`` has the wrong size.
    """
    _check_size(data, SERVO_INFO_SIZE, "servo info")
    v = SERVO_INFO_STRUCT.unpack(data)
    stray = None if v[8] == STRAY_SERVO_ID_NONE else int(v[8])
    return ServoInfo((v[0], v[1], v[2], v[3]), (v[4], v[5], v[6], v[7]), stray)


def _int32(values: ArrayLike, scale: float, name: str) -> list[int]:
    return _int32_of(np.asarray(values, dtype=np.float64).reshape(-1).tolist(), scale, name)


def _int32_of(floats: list[float], scale: float, name: str) -> list[int]:
    # Plain floats: numpy's per-call overhead dwarfs the work on four numbers. round() rounds
    # half to even as np.rint does; clipping before rounding gives the same ints.
    if not all(map(math.isfinite, floats)):
        raise ProtocolError(f"{name} must be finite, got {floats}")
    return [round(min(max(x * scale, -_INT32_MAX), _INT32_MAX)) for x in floats]


def encode_poll_block(state: BoardState) -> bytes:
    """The bytes a device holds at 64..171 for ``state`` (the inverse of :func:`decode_poll_block`).

    Used by device emulators and tests; values are rounded to the table's units.
    """
    return POLL_STRUCT.pack(
        state.millis_ms & 0xFFFFFFFF,
        state.heartbeat_echo & 0xFFFFFFFF,
        int(state.status),
        round(state.battery_v * 1e3),
        *state.hw_error_status,
        *_int32(state.wheel_velocity_rad_s, 1e3, "wheel_velocity_rad_s"),
        *_int32(state.wheel_position_rad, 1e3, "wheel_position_rad"),
        *(int(np.clip(x, -32768, 32767)) for x in _int32(state.wheel_load, 1e3, "wheel_load")),
        *(float(x) for x in state.gyro_rad_s),
        *(float(x) for x in state.accel_m_s2),
        *(float(x) for x in state.orientation_wxyz),
        state.bad_frame_count,
        state.timeout_count,
        *state.wheel_state,
    )


def encode_goals(wheel_speeds_rad_s: ArrayLike, heartbeat: int) -> bytes:
    """The :data:`GOAL_BLOCK_SIZE` bytes to write at :data:`GOAL_BLOCK_ADDRESS`.

    Args:
        wheel_speeds_rad_s: Shape (4,): FL, FR, RL, RR wheel speeds, rad/s, wheel frame.
        heartbeat: Cycle counter (taken modulo 2**32).

    Raises:
        ProtocolError: Not four finite speeds.
    """
    speeds = np.asarray(wheel_speeds_rad_s, dtype=np.float64)
    if speeds.shape != (4,):
        raise ProtocolError(f"expected 4 wheel speeds, got shape {speeds.shape}")
    goals_mrad_s = _int32_of(speeds.tolist(), 1e3, "wheel speeds")
    return GOAL_STRUCT.pack(heartbeat & 0xFFFFFFFF, *goals_mrad_s)


def decode_goals(data: bytes) -> tuple[int, FloatArray]:
    """Inverse of :func:`encode_goals`: ``(heartbeat, wheel speeds rad/s)``."""
    if len(data) != GOAL_BLOCK_SIZE:
        raise ProtocolError(f"goal block is {GOAL_BLOCK_SIZE} bytes, got {len(data)}")
    heartbeat, *mrad = GOAL_STRUCT.unpack(data)
    return heartbeat, _frozen(mrad, 1e-3)


def encode_field(name: str, value: int) -> bytes:
    """Bytes of a scalar integer field, e.g. ``encode_field("cmd_timeout_ms", 200)``.

    Raises:
        ProtocolError: Unknown or array field, a float field, or a value out of the field's range.
    """
    field = FIELD.get(name)
    if field is None or field.count != 1 or field.fmt == "f":
        raise ProtocolError(f"{name!r} is not a scalar integer field of the control table")
    low = field.min_value if field.min_value is not None else 0
    high = field.max_value if field.max_value is not None else 2 ** (8 * field.size) - 1
    if not low <= value <= high:
        raise ProtocolError(f"{name} = {value} out of the allowed range {low}..{high}")
    return struct.pack("<" + field.fmt, value)


def battery_fraction(voltage_v: float, *, cells: int = 3) -> float:
    """Rough state of charge of a LiPo from its resting voltage: 3.3 V/cell = 0, 4.2 V/cell = 1."""
    if not math.isfinite(voltage_v):
        return math.nan
    return float(np.clip((voltage_v / cells - 3.3) / (4.2 - 3.3), 0.0, 1.0))
