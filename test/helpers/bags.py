"""Helpers for the bringup tests: write small bags with rosbags' own serializer."""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
ODOM = "nav_msgs/msg/Odometry"
T0_NS = 50 * 1_000_000_000
"""Bag time of the first message of :func:`circle_run_bag`, ns."""

SUMMARY_KEYS = {
    "trajectory",
    "heading",
    "odom_source",
    "sim_duration_s",
    "wall_duration_s",
    "mean_error_m",
    "max_error_m",
    "rmse_m",
    "cross_track_mean_m",
    "bag",
}
"""Keys every ``summary.json`` has."""


def odom_msg(
    stamp_ns: int,
    x: float,
    y: float,
    yaw: float,
    *,
    v: Sequence[float] = (0.0, 0.0, 0.0),
    frame_id: str = "odom",
    child_frame_id: str = "base_link",
    z: float = 0.0,
    cov: float = 0.0,
    pose_covariance: Sequence[float] | None = None,
) -> Any:
    return T[ODOM](
        header=T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](
                sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000
            ),
            frame_id=frame_id,
        ),
        child_frame_id=child_frame_id,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=x, y=y, z=z),
                orientation=T["geometry_msgs/msg/Quaternion"](
                    x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
                ),
            ),
            covariance=np.full(36, cov)
            if pose_covariance is None
            else np.asarray(pose_covariance, dtype=np.float64),
        ),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](
                linear=T["geometry_msgs/msg/Vector3"](x=v[0], y=v[1], z=0.0),
                angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=v[2]),
            ),
            covariance=np.zeros(36),
        ),
    )


def twist_msg(vx: float, vy: float, wz: float) -> Any:
    return T["geometry_msgs/msg/Twist"](
        linear=T["geometry_msgs/msg/Vector3"](x=vx, y=vy, z=0.0),
        angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=wz),
    )


def twist_stamped_msg(stamp_ns: int, vx: float, vy: float, wz: float) -> Any:
    return T["geometry_msgs/msg/TwistStamped"](
        header=T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](
                sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000
            ),
            frame_id="base_link",
        ),
        twist=twist_msg(vx, vy, wz),
    )


def status_msg(**fields: Any) -> Any:
    return T["std_msgs/msg/String"](data=json.dumps(fields))


def write_bag(
    path: Path,
    messages: Iterable[tuple[str, str, int, Any]],
    *,
    storage: str = "mcap",
    compressed: bool = False,
) -> Path:
    """Write ``(topic, msgtype, bag time ns, message)`` tuples (in the order given)."""
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    writer = Writer(path, version=9, storage_plugin=plugin)
    if compressed:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    connections: dict[str, Any] = {}
    with writer:
        for topic, msgtype, t_ns, msg in messages:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=STORE)
            writer.write(connections[topic], t_ns, bytes(STORE.serialize_cdr(msg, msgtype)))
    return path


def circle(t_s: float, radius_m: float = 1.0, period_s: float = 10.0) -> tuple[float, float, float]:
    """Pose on a circle at time t (tangent heading)."""
    theta = 2 * math.pi * t_s / period_s
    return radius_m * math.cos(theta), radius_m * math.sin(theta), theta + math.pi / 2


def read_back(bag: Path) -> dict[str, list[Any]]:
    """Every message of a bag deserialized, by topic (plus ``__types__`` and ``__hashes__``)."""
    out: dict[str, list[Any]] = {}
    with Reader(bag) as reader:
        for conn, _, data in reader.messages():
            out.setdefault(conn.topic, []).append(STORE.deserialize_cdr(data, conn.msgtype))
        types = {c.topic: c.msgtype for c in reader.connections}
        hashes = {c.topic: c.digest for c in reader.connections}
    out["__types__"] = [types]
    out["__hashes__"] = [hashes]
    return out


def independent_messages(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    """(bag time ns, bytes) per topic of a bag's storage file, read without this suite's code.

    MCAP: the ``mcap`` library's stream reader, record by record, until the file ends or is cut
    (an unclosed file has no summary). sqlite3: Python's ``sqlite3`` module (committed rows).
    """
    import sqlite3  # noqa: PLC0415

    from mcap.exceptions import McapError  # noqa: PLC0415
    from mcap.records import Channel, Message  # noqa: PLC0415
    from mcap.stream_reader import StreamReader  # noqa: PLC0415

    out: dict[str, list[tuple[int, bytes]]] = {}
    for path in sorted(bag.glob("*.mcap")):
        topics: dict[int, str] = {}
        with path.open("rb") as file:
            try:
                for rec in StreamReader(file).records:
                    if isinstance(rec, Channel):
                        topics[rec.id] = rec.topic
                        out.setdefault(rec.topic, [])
                    elif isinstance(rec, Message):
                        out[topics[rec.channel_id]].append((rec.log_time, bytes(rec.data)))
            except (McapError, EOFError, ValueError, struct.error):
                pass  # the end of what was written
    for path in sorted(bag.glob("*.db3")):
        db = sqlite3.connect(str(path))
        try:
            names = dict(db.execute("SELECT id, name FROM topics"))
            for name in names.values():
                out.setdefault(name, [])
            for tid, t, data in db.execute("SELECT topic_id, timestamp, data FROM messages"):
                out[names[tid]].append((int(t), bytes(data)))
        finally:
            db.close()
    return out


def odom_x(data: bytes) -> float:
    """``pose.pose.position.x`` of a serialized Odometry."""
    return float(STORE.deserialize_cdr(data, ODOM).pose.pose.position.x)


def circle_run_bag(
    path: Path,
    *,
    seconds: float = 20.0,
    offset=lambda t: (0.01, 0.0),
    actual_topic: str = "/ground_truth/odom",
    actual_rate_hz: float = 200.0,
    actual_shift_s: float = 0.0,
    lap_s: float | None = None,
    laps: int | None = None,
    stamped_cmd: bool = False,
    storage: str = "mcap",
) -> Path:
    """A run as the runner records it: a circle at 50 Hz on the reference.

    The actual pose is the reference + ``offset(t)``, at its own rate, on ``actual_topic``.
    """
    msgs = []
    for i in range(int(seconds * 50) + 1):
        t = i / 50
        x, y, yaw = circle(t)
        t_ns = T0_NS + round(t * 1e9)
        msgs.append(
            ("/trajectory/reference", ODOM, t_ns, odom_msg(t_ns, x, y, yaw, v=(0.6, 0, 0.6)))
        )
        cmd_type = "geometry_msgs/msg/TwistStamped" if stamped_cmd else "geometry_msgs/msg/Twist"
        cmd = twist_stamped_msg(t_ns, 0.5, 0.1, 0.6) if stamped_cmd else twist_msg(0.5, 0.1, 0.6)
        msgs.append(("/cmd_vel", cmd_type, t_ns, cmd))
        if i % 25 == 0:
            status = {"state": "running", "t_s": t, "trajectory": "circle", "heading": "tangent"}
            if lap_s is not None:
                status.update(lap_duration_s=lap_s, laps=laps, lap=int(t // lap_s) + 1)
            msgs.append(("/trajectory/status", "std_msgs/msg/String", t_ns, status_msg(**status)))
    for i in range(int(seconds * actual_rate_hz) + 1):
        t = i / actual_rate_hz + actual_shift_s
        x, y, yaw = circle(t)
        dx, dy = offset(t)
        t_ns = T0_NS + round(t * 1e9)
        msgs.append(
            (actual_topic, ODOM, t_ns, odom_msg(t_ns, x + dx, y + dy, yaw, v=(0.61, 0, 0.6)))
        )
    msgs.sort(key=lambda m: m[2])
    return write_bag(path, msgs, storage=storage)
