"""The vectorised bag reader and Odometry decoder give exactly what rosbags gives."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from helpers.bags import ODOM, STORE, odom_msg, status_msg, write_bag
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, Writer

from mecanum_bringup import bagio
from mecanum_bringup.bagio import storage_mcap
from mecanum_bringup.errors import BagError


def _messages(n: int, rng: np.random.Generator) -> list[tuple[str, str, int, object]]:
    """Odometry on two topics, interleaved with status strings; a few odd frame ids."""
    out: list[tuple[str, str, int, object]] = []
    for i in range(n):
        t = 1_000_000_000 + i * 10_000_000
        frame = "odom" if i % 17 else "a_much_longer_frame"  # differing layout: fallback path
        child = "base_link" if i % 23 else "b"
        x, y, yaw, vx, vy, wz, z = rng.normal(size=7)
        out.append(
            (
                "/odom",
                ODOM,
                t,
                odom_msg(
                    t + 7, x, y, yaw, v=(vx, vy, wz), z=z, frame_id=frame, child_frame_id=child
                ),
            )
        )
        out.append(("/ground_truth/odom", ODOM, t + 1, odom_msg(t, -x, y, yaw, cov=0.5)))
        if i % 10 == 0:
            out.append(("/trajectory/status", "std_msgs/msg/String", t, status_msg(i=i)))
    return out


def _reference_decode(bag: Path, topic: str) -> dict[str, np.ndarray]:
    """Decode with rosbags, one object per message."""
    cols: dict[str, list] = {"stamp": [], "log": [], "pos": [], "quat": [], "lin": [], "ang": []}
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for _, t, data in reader.messages(connections=conns):
            m = STORE.deserialize_cdr(data, ODOM)
            p, q, tw = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
            cols["stamp"].append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
            cols["log"].append(t)
            cols["pos"].append((p.x, p.y, p.z))
            cols["quat"].append((q.x, q.y, q.z, q.w))
            cols["lin"].append((tw.linear.x, tw.linear.y, tw.linear.z))
            cols["ang"].append((tw.angular.x, tw.angular.y, tw.angular.z))
    return {k: np.asarray(v) for k, v in cols.items()}


@pytest.mark.parametrize(
    ("storage", "compressed"), [("mcap", False), ("mcap", True), ("sqlite3", False)]
)
def test_vectorised_decode_equals_rosbags_deserializer(tmp_path, storage, compressed):
    rng = np.random.default_rng(7)
    bag = write_bag(tmp_path / "bag", _messages(300, rng), storage=storage, compressed=compressed)
    for topic in ("/odom", "/ground_truth/odom"):
        expected = _reference_decode(bag, topic)
        with bagio.open_bag(bag) as reader:
            raw = bagio.read_raw(reader, topic)
            got = bagio.decode_odometry(raw)
        assert len(got) == 300
        np.testing.assert_array_equal(got.stamp_ns, expected["stamp"])
        np.testing.assert_array_equal(got.log_time_ns, expected["log"])
        np.testing.assert_array_equal(got.position, expected["pos"])
        np.testing.assert_array_equal(got.orientation_xyzw, expected["quat"])
        np.testing.assert_array_equal(got.linear, expected["lin"])
        np.testing.assert_array_equal(got.angular, expected["ang"])
    # /odom had messages with other frame-id lengths: those went through the deserializer
    with bagio.open_bag(bag) as reader:
        odd = bagio.decode_odometry(bagio.read_raw(reader, "/odom"))
        even = bagio.decode_odometry(bagio.read_raw(reader, "/ground_truth/odom"))
    assert odd.fallback_count == len({i for i in range(300) if i % 17 == 0 or i % 23 == 0})
    assert even.fallback_count == 0
    assert (even.frame_id, even.child_frame_id) == ("odom", "base_link")


def test_yaw_of_decoded_orientation(tmp_path):
    yaws = [0.0, 1.0, -2.5, math.pi - 1e-6]
    msgs = [("/odom", ODOM, i + 1, odom_msg(i + 1, 0.0, 0.0, yaw)) for i, yaw in enumerate(yaws)]
    bag = write_bag(tmp_path / "bag", msgs)
    with bagio.open_bag(bag) as reader:
        got = bagio.decode_odometry(bagio.read_raw(reader, "/odom"))
    np.testing.assert_allclose(got.yaw_rad, yaws, atol=1e-12)


def test_encode_odometry_matches_rosbags_serializer():
    rng = np.random.default_rng(3)
    n = 20
    stamps = rng.integers(0, 2**40, n)
    pos, lin, ang = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    quat = rng.normal(size=(n, 4))
    rows = bagio.encode_odometry(
        stamp_ns=stamps,
        position=pos,
        orientation_xyzw=quat,
        linear=lin,
        angular=ang,
        frame_id="map",
        child_frame_id="robot",
    )
    t = STORE.types
    for i in range(n):
        msg = odom_msg(int(stamps[i]), 0.0, 0.0, 0.0, frame_id="map", child_frame_id="robot")
        msg.pose.pose.position = t["geometry_msgs/msg/Point"](*pos[i])
        msg.pose.pose.orientation = t["geometry_msgs/msg/Quaternion"](*quat[i])
        msg.twist.twist.linear = t["geometry_msgs/msg/Vector3"](*lin[i])
        msg.twist.twist.angular = t["geometry_msgs/msg/Vector3"](*ang[i])
        assert rows[i].tobytes() == bytes(STORE.serialize_cdr(msg, ODOM))


def test_read_raw_keeps_bag_time_order_and_bytes(tmp_path):
    rng = np.random.default_rng(5)
    messages = _messages(50, rng)
    bag = write_bag(tmp_path / "bag", messages)
    with bagio.open_bag(bag) as reader:
        raw = bagio.read_raw(reader, "/trajectory/status")
        strings = bagio.deserialize_all(raw)
    assert [s.data for s in strings] == [
        m.data for tp, _, _, m in messages if tp.endswith("status")
    ]
    assert np.all(np.diff(raw.log_time_ns) >= 0)


def test_missing_topic_and_missing_bag_are_bag_errors(tmp_path):
    bag = write_bag(tmp_path / "bag", [("/odom", ODOM, 1, odom_msg(1, 0, 0, 0))])
    with bagio.open_bag(bag) as reader, pytest.raises(BagError, match="no topic /imu"):
        bagio.read_raw(reader, "/imu")
    with pytest.raises(BagError, match="no such bag"), bagio.open_bag(tmp_path / "nope"):
        pass


def test_truncated_mcap_is_a_bag_error(tmp_path):
    bag = write_bag(
        tmp_path / "bag", [("/odom", ODOM, i + 1, odom_msg(i, 0, 0, 0)) for i in range(50)]
    )
    mcap = bag / "bag.mcap"
    mcap.write_bytes(mcap.read_bytes()[:-200])
    with pytest.raises(BagError, match="truncated or corrupt"), bagio.open_bag(bag):
        pass


@pytest.mark.parametrize(("storage", "source"), [("mcap", "mcap-index"), ("sqlite3", "sqlite3")])
def test_fast_path_reads_the_storage_files_itself(tmp_path, storage, source):
    rng = np.random.default_rng(11)
    bag = write_bag(tmp_path / "bag", _messages(40, rng), storage=storage)
    with bagio.open_bag(bag) as reader:
        assert bagio.read_raw(reader, "/odom").source == source


def test_fallback_to_the_rosbags_public_reader_gives_the_same_messages(tmp_path, monkeypatch):
    rng = np.random.default_rng(12)
    bag = write_bag(tmp_path / "bag", _messages(60, rng))
    with bagio.open_bag(bag) as reader:
        fast = bagio.read_raw(reader, "/odom")

    def unsupported(*_args: object) -> None:
        msg = "a layout this reader does not know"
        raise storage_mcap.UnsupportedMcap(msg)

    monkeypatch.setattr(storage_mcap, "read_topic", unsupported)
    with bagio.open_bag(bag) as reader:
        slow = bagio.read_raw(reader, "/odom")
    assert (fast.source, slow.source) == ("mcap-index", "rosbags")
    assert [fast.message(i) for i in range(len(fast))] == [
        slow.message(i) for i in range(len(slow))
    ]
    np.testing.assert_array_equal(fast.log_time_ns, slow.log_time_ns)


def test_per_message_compression_takes_the_public_reader(tmp_path):
    writer = Writer(tmp_path / "bag", version=9)
    writer.set_compression(CompressionMode.MESSAGE, CompressionFormat.ZSTD)
    with writer:
        conn = writer.add_connection("/odom", ODOM, typestore=STORE)
        for i in range(20):
            writer.write(conn, i + 1, bytes(STORE.serialize_cdr(odom_msg(i, i, 0, 0), ODOM)))
    with bagio.open_bag(tmp_path / "bag") as reader:
        raw = bagio.read_raw(reader, "/odom")
        odom = bagio.decode_odometry(raw)
    assert raw.source == "rosbags"
    np.testing.assert_array_equal(odom.position[:, 0], np.arange(20.0))


def test_decode_strings_equals_the_deserializer(tmp_path):
    texts = ["", "a", '{"state": "running"}', "é" * 7, "x" * 1001]
    msgs = [
        ("/s", "std_msgs/msg/String", i + 1, STORE.types["std_msgs/msg/String"](data=t))
        for i, t in enumerate(texts)
    ]
    bag = write_bag(tmp_path / "bag", msgs)
    with bagio.open_bag(bag) as reader:
        raw = bagio.read_raw(reader, "/s")
    assert bagio.decode_strings(raw) == [m.data for m in bagio.deserialize_all(raw)] == texts
