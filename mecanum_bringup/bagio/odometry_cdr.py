"""The ``nav_msgs/msg/Odometry`` CDR codec, vectorised with numpy.

The CDR layout of an Odometry message depends only on the lengths of its two frame-id strings;
the offsets are computed from a message with the most common string lengths, and each message is
checked (size, encapsulation, both string lengths) before its fields are sliced out. A message
whose layout differs is decoded by the ``rosbags`` deserializer instead, so the result is always
the same as the deserializer's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.typesys.store import Typestore

from mecanum_bringup.bagio.messages import ODOMETRY_TYPE, RawMessages, gather_bytes, typestore
from mecanum_bringup.errors import BagError
from mecanum_kinematics.cdr import CDR_LE as _CDR_LE
from mecanum_kinematics.cdr import OdometryLayout


@dataclass(frozen=True)
class OdometryArrays:
    """Decoded ``nav_msgs/Odometry`` messages (the pose covariance too; not the twist's).

    Attributes:
        stamp_ns: ``header.stamp`` of each message, shape (N,), int64, ns.
        log_time_ns: Bag timestamp of each message, shape (N,), int64, ns.
        position: ``pose.pose.position`` (x, y, z), shape (N, 3), m.
        orientation_xyzw: ``pose.pose.orientation`` (x, y, z, w), shape (N, 4).
        linear: ``twist.twist.linear`` (x, y, z), shape (N, 3), m/s, in ``child_frame_id``.
        angular: ``twist.twist.angular`` (x, y, z), shape (N, 3), rad/s.
        pose_covariance: ``pose.covariance`` (row-major 6x6 of x, y, z, roll, pitch, yaw),
            shape (N, 36).
        frame_id: ``header.frame_id`` of the common layout ("" when there are no messages).
        child_frame_id: ``child_frame_id`` of the common layout.
        fallback_count: Messages decoded by the ``rosbags`` deserializer (layout differed).
    """

    stamp_ns: NDArray[np.int64]
    log_time_ns: NDArray[np.int64]
    position: NDArray[np.float64]
    orientation_xyzw: NDArray[np.float64]
    linear: NDArray[np.float64]
    angular: NDArray[np.float64]
    pose_covariance: NDArray[np.float64]
    frame_id: str
    child_frame_id: str
    fallback_count: int

    @property
    def planar_pose_covariance(self) -> NDArray[np.float64]:
        """Covariance of ``(x, y, yaw)`` of each message, shape (N, 3, 3)."""
        full = self.pose_covariance.reshape(-1, 6, 6)
        index = np.array([0, 1, 5])
        planar: NDArray[np.float64] = full[:, index[:, None], index[None, :]]
        return planar

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])

    @property
    def yaw_rad(self) -> NDArray[np.float64]:
        """Heading (rotation about z) of each orientation, shape (N,), rad in (-pi, pi]."""
        x, y, z, w = self.orientation_xyzw.T
        yaw: NDArray[np.float64] = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return yaw


# --- the fixed CDR layout of nav_msgs/Odometry ---------------------------------------------


def decode_odometry(raw: RawMessages, *, store: Typestore | None = None) -> OdometryArrays:
    """Decode Odometry messages with numpy slicing (the deserializer only for odd messages).

    Args:
        raw: Messages of an Odometry topic.
        store: Typestore for the fallback deserializer (default: Jazzy).

    Returns:
        The decoded fields, one row per message, in the order of ``raw``.

    Raises:
        BagError: The topic is not ``nav_msgs/msg/Odometry`` or a message cannot be decoded.
    """
    if raw.msgtype != ODOMETRY_TYPE:
        msg = f"expected {ODOMETRY_TYPE}, the topic has {raw.msgtype}"
        raise BagError(msg)
    n = len(raw)
    stamp_ns = np.zeros(n, dtype=np.int64)
    position = np.zeros((n, 3))
    orientation = np.zeros((n, 4))
    linear = np.zeros((n, 3))
    angular = np.zeros((n, 3))
    pose_cov = np.zeros((n, 36))
    frame_id = child_frame_id = ""
    ok = np.zeros(n, dtype=bool)
    layout: OdometryLayout | None = None
    if n:
        template = raw.message(_most_common_layout(raw))
        layout = OdometryLayout.from_message(template)
        if layout is not None:
            frame_id = template[16 : 16 + layout.frame_len - 1].decode("utf-8", "replace")
            at = layout.child_len_offset + 4
            child_frame_id = template[at : at + layout.child_len - 1].decode("utf-8", "replace")
            _decode_blocks(
                raw,
                layout,
                ok=ok,
                stamp_ns=stamp_ns,
                position=position,
                orientation=orientation,
                linear=linear,
                angular=angular,
                pose_covariance=pose_cov,
            )
    bad = np.flatnonzero(~ok)
    if bad.size:
        deserialize = (store or typestore()).deserialize_cdr
        for i in bad:
            try:
                m: Any = deserialize(raw.message(int(i)), ODOMETRY_TYPE)
            except Exception as err:  # the deserializer raises several types
                msg = f"cannot decode Odometry message {int(i)}: {err}"
                raise BagError(msg) from err
            stamp_ns[i] = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            p, q, v = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
            position[i] = (p.x, p.y, p.z)
            orientation[i] = (q.x, q.y, q.z, q.w)
            linear[i] = (v.linear.x, v.linear.y, v.linear.z)
            angular[i] = (v.angular.x, v.angular.y, v.angular.z)
            pose_cov[i] = np.asarray(m.pose.covariance, dtype=np.float64)
            if layout is None and i == 0:
                frame_id, child_frame_id = m.header.frame_id, m.child_frame_id
    return OdometryArrays(
        stamp_ns=stamp_ns,
        log_time_ns=raw.log_time_ns.copy(),
        position=position,
        orientation_xyzw=orientation,
        linear=linear,
        angular=angular,
        pose_covariance=pose_cov,
        frame_id=frame_id,
        child_frame_id=child_frame_id,
        fallback_count=int(bad.size),
    )


def _mode(values: NDArray[Any]) -> Any:
    uniques, counts = np.unique(values, return_counts=True)
    return uniques[np.argmax(counts)]


def _most_common_layout(raw: RawMessages) -> int:
    """Index of a message with the most common pair of frame-id lengths (the template)."""
    rows = np.flatnonzero(raw.sizes >= 20)
    if rows.size == 0:
        return 0
    frame_len = gather_bytes(raw.buffer, raw.starts[rows], 16).view("<u4")[:, 3]
    common_frame_len = int(_mode(frame_len))
    child_at = OdometryLayout.for_strings(common_frame_len, 0).child_len_offset
    rows = rows[(frame_len == common_frame_len) & (raw.sizes[rows] >= child_at + 4)]
    if rows.size == 0:
        return 0
    child_len = gather_bytes(raw.buffer, raw.starts[rows] + child_at, 4).view("<u4")[:, 0]
    return int(rows[np.flatnonzero(child_len == _mode(child_len))[0]])


def _decode_blocks(
    raw: RawMessages,
    layout: OdometryLayout,
    *,
    ok: NDArray[np.bool_],
    stamp_ns: NDArray[np.int64],
    position: NDArray[np.float64],
    orientation: NDArray[np.float64],
    linear: NDArray[np.float64],
    angular: NDArray[np.float64],
    pose_covariance: NDArray[np.float64],
) -> None:
    """Slice the fields of every message whose layout equals ``layout`` (rows set in ``ok``)."""
    rows = np.flatnonzero(raw.sizes == layout.size)
    starts = raw.starts[rows]
    # 4-byte words at offsets 0 (encapsulation), 4 (sec), 8 (nanosec), 12 (frame_id length).
    head = gather_bytes(raw.buffer, starts, 16).view("<u4")
    child_len = gather_bytes(raw.buffer, starts + layout.child_len_offset, 4).view("<u4")[:, 0]
    good = (
        ((head[:, 0] & 0xFFFF) == int.from_bytes(_CDR_LE, "little"))
        & (head[:, 3] == layout.frame_len)
        & (child_len == layout.child_len)
    )
    if not np.all(good):
        rows, starts, head = rows[good], starts[good], head[good]
    ok[rows] = True
    stamp_ns[rows] = head[:, 1].view("<i4").astype(np.int64) * 1_000_000_000 + head[:, 2]
    pose = gather_bytes(raw.buffer, starts + layout.pose_offset, 56).view("<f8")
    twist = gather_bytes(raw.buffer, starts + layout.twist_offset, 48).view("<f8")
    position[rows] = pose[:, 0:3]
    orientation[rows] = pose[:, 3:7]
    linear[rows] = twist[:, 0:3]
    angular[rows] = twist[:, 3:6]
    # The 36 doubles of pose.covariance follow the 7 of the pose.
    pose_covariance[rows] = gather_bytes(raw.buffer, starts + layout.pose_offset + 56, 288).view(
        "<f8"
    )


def encode_odometry(
    *,
    stamp_ns: NDArray[np.int64],
    position: NDArray[np.float64],
    orientation_xyzw: NDArray[np.float64],
    linear: NDArray[np.float64],
    angular: NDArray[np.float64],
    frame_id: str = "odom",
    child_frame_id: str = "base_link",
    store: Typestore | None = None,
) -> NDArray[np.uint8]:
    """Serialize many Odometry messages at once (zero covariances).

    One message is serialized by ``rosbags`` as a template; the numbers of every message are
    then written into copies of it with numpy. Used to generate large test and benchmark bags.

    Args:
        stamp_ns: Header stamps, shape (N,), ns.
        position: Positions, shape (N, 3), m.
        orientation_xyzw: Quaternions, shape (N, 4).
        linear: Linear twist, shape (N, 3), m/s.
        angular: Angular twist, shape (N, 3), rad/s.
        frame_id: ``header.frame_id`` of every message.
        child_frame_id: ``child_frame_id`` of every message.
        store: Typestore (default: Jazzy).

    Returns:
        Serialized messages, shape (N, size), uint8; row i is message i.
    """
    ts = store or typestore()
    t = ts.types
    template = t[ODOMETRY_TYPE](
        header=t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=frame_id
        ),
        child_frame_id=child_frame_id,
        pose=t["geometry_msgs/msg/PoseWithCovariance"](
            pose=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
            covariance=np.zeros(36),
        ),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t["geometry_msgs/msg/Twist"](
                linear=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            ),
            covariance=np.zeros(36),
        ),
    )
    first = bytes(ts.serialize_cdr(template, ODOMETRY_TYPE))
    layout = OdometryLayout.from_message(first)
    if layout is None:  # pragma: no cover (rosbags always writes little-endian CDR)
        msg = "unexpected CDR layout of a serialized Odometry"
        raise BagError(msg)
    n = int(np.asarray(stamp_ns).shape[0])
    out = np.tile(np.frombuffer(first, dtype=np.uint8), (n, 1))
    stamps = np.asarray(stamp_ns, dtype=np.int64)
    sec_nsec = np.stack([stamps // 1_000_000_000, stamps % 1_000_000_000], axis=1)
    out[:, 4:12] = sec_nsec.astype("<u4").view(np.uint8).reshape(n, 8)
    pose = np.hstack([position, orientation_xyzw]).astype("<f8")
    out[:, layout.pose_offset : layout.pose_offset + 56] = pose.view(np.uint8).reshape(n, 56)
    twist = np.hstack([linear, angular]).astype("<f8")
    out[:, layout.twist_offset : layout.twist_offset + 48] = twist.view(np.uint8).reshape(n, 48)
    return out
