"""Messages in CDR read without rclpy's message conversion (pure): Odometry, JointState.

A subscription that asks for the raw bytes skips rclpy's conversion of the whole message (two
36-double covariances, two twists) into Python objects, which costs more than the tracker's
control step; the tracker needs the stamp and the planar pose only. The layout of an Odometry
depends only on the lengths of its two frame-id strings (:class:`OdometryLayout`); the
vectorised bag decoder (``mecanum_bringup.bagio.odometry_cdr``) uses the same layout.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import NamedTuple

from mecanum_kinematics.frames import yaw_from_quaternion

CDR_LE = b"\x00\x01"
"""Encapsulation kind of little-endian plain CDR (what ROS 2 writes)."""

_STAMP = struct.Struct("<iI")
_POSE = struct.Struct("<7d")  # position x y z, orientation x y z w


@dataclass(frozen=True)
class OdometryLayout:
    """Byte offsets of the fields of a serialized Odometry (counted from the CDR header).

    The layout is fixed once the lengths of ``header.frame_id`` and ``child_frame_id`` are
    known (each CDR string is a uint32 length, including the NUL, then the characters).

    Attributes:
        frame_len_offset: Offset of the frame_id length field.
        child_len_offset: Offset of the child_frame_id length field.
        frame_len: Value of the frame_id length field (characters + 1).
        child_len: Value of the child_frame_id length field.
        pose_offset: Offset of ``pose.pose.position.x`` (7 doubles: position, orientation).
        twist_offset: Offset of ``twist.twist.linear.x`` (6 doubles: linear, angular).
        size: Total size of the message in bytes.
    """

    frame_len_offset: int
    child_len_offset: int
    frame_len: int
    child_len: int
    pose_offset: int
    twist_offset: int
    size: int

    @classmethod
    def for_strings(cls, frame_len: int, child_len: int) -> OdometryLayout:
        """The layout for string length fields ``frame_len`` and ``child_len`` (with NULs)."""
        # CDR aligns relative to the end of the 4-byte encapsulation header.
        body = 8 + 4 + frame_len  # stamp (sec, nanosec), length, characters
        body = (body + 3) & ~3
        child_len_offset = 4 + body
        body += 4 + child_len
        body = (body + 7) & ~7
        pose = 4 + body
        return cls(16 - 4, child_len_offset, frame_len, child_len, pose, pose + 344, pose + 680)

    @classmethod
    def from_message(cls, data: bytes) -> OdometryLayout | None:
        """The layout of one serialized message, or None if it is not plain little-endian CDR."""
        if len(data) < 20 or data[:2] != CDR_LE:
            return None
        (frame_len,) = struct.unpack_from("<I", data, 12)
        child_at = cls.for_strings(frame_len, 0).child_len_offset
        if child_at + 4 > len(data):
            return None
        (child_len,) = struct.unpack_from("<I", data, child_at)
        layout = cls.for_strings(frame_len, child_len)
        return layout if layout.size == len(data) else None


def odometry_planar_pose(data: bytes) -> tuple[float, float, float, float] | None:
    """``(stamp_s, x_m, y_m, yaw_rad)`` of one serialized Odometry.

    Returns:
        None when ``data`` is not a whole little-endian CDR Odometry (then deserialize it).
    """
    layout = OdometryLayout.from_message(data)
    if layout is None:
        return None
    sec, nanosec = _STAMP.unpack_from(data, 4)
    x, y, _, qx, qy, qz, qw = _POSE.unpack_from(data, layout.pose_offset)
    return sec + nanosec * 1e-9, x, y, yaw_from_quaternion(qx, qy, qz, qw)


_U32 = struct.Struct("<I")


class JointStateFields(NamedTuple):
    """The stamp, joint names, positions and velocities of a ``sensor_msgs/JointState``."""

    stamp_s: float
    names: tuple[str, ...]
    positions: tuple[float, ...]
    velocities: tuple[float, ...]


def joint_state_fields(data: bytes) -> JointStateFields | None:
    """Stamp, names, positions and velocities of one serialized JointState (efforts unread).

    Returns:
        None when ``data`` is not a well-formed little-endian CDR JointState.
    """
    if len(data) < 16 or data[:2] != CDR_LE:
        return None
    try:
        sec, nanosec = _STAMP.unpack_from(data, 4)
        at = _skip_string(data, 12)  # header.frame_id
        (count,) = _U32.unpack_from(data, _aligned(at, 4))
        at = _aligned(at, 4) + 4
        names = []
        for _ in range(count):
            start = _aligned(at, 4)
            (length,) = _U32.unpack_from(data, start)
            if length < 1 or start + 4 + length > len(data):
                return None
            names.append(data[start + 4 : start + 3 + length].decode())
            at = start + 4 + length
        positions, at = _doubles(data, at)
        velocities, at = _doubles(data, at)
    except (struct.error, UnicodeDecodeError):
        return None
    return JointStateFields(sec + nanosec * 1e-9, tuple(names), positions, velocities)


def _doubles(data: bytes, at: int) -> tuple[tuple[float, ...], int]:
    """The CDR ``sequence<double>`` whose length field is at ``at`` (aligned here), and its end."""
    start = _aligned(at, 4)
    count = int(_U32.unpack_from(data, start)[0])
    if not count:
        return (), start + 4
    first = _aligned(start + 4, 8)
    return struct.unpack_from(f"<{count}d", data, first), first + 8 * count


def _aligned(offset: int, size: int) -> int:
    """``offset`` (counted from the message start) aligned as CDR aligns: after its header."""
    return 4 + ((offset - 4 + size - 1) & -size)


def _skip_string(data: bytes, at: int) -> int:
    """The offset after the CDR string whose length field is at ``at`` (4-aligned)."""
    length = int(_U32.unpack_from(data, at)[0])
    end = at + 4 + length
    if length < 1 or end > len(data):
        raise struct.error("string beyond the message")
    return end
