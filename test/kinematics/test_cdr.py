"""Reading the stamp and planar pose of a serialized Odometry in place, against rclpy's own
serializer: every frame-id length (each shifts the alignment), and a fallback for the rest."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")

from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message

from mecanum_kinematics.cdr import odometry_planar_pose
from mecanum_kinematics.ros_convert import fill_odometry, odometry_planar_sample, seconds_to_stamp

finite = st.floats(-1e6, 1e6, allow_nan=False)
frame = st.text(st.characters(codec="ascii", categories=("L", "N")), max_size=13)


@given(
    stamp_s=st.floats(0.0, 2e9, allow_nan=False),
    x=finite,
    y=finite,
    yaw=st.floats(-math.pi, math.pi),
    frame_id=frame,
    child=frame,
)
def test_the_pose_read_in_place_is_the_deserialized_one(stamp_s, x, y, yaw, frame_id, child):
    msg = fill_odometry(
        Odometry(),
        stamp=seconds_to_stamp(stamp_s),
        frame_id=frame_id,
        child_frame_id=child,
        pose_xyyaw=[x, y, yaw],
        twist_body=[0.1, 0.2, 0.3],
    )
    got = odometry_planar_pose(serialize_message(msg))
    assert got is not None
    stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    assert got[:3] == (stamp, x, y)
    assert got[3] == pytest.approx(yaw, abs=1e-12)


def test_what_is_not_a_whole_little_endian_message_is_left_to_the_deserializer():
    msg = fill_odometry(
        Odometry(), stamp=seconds_to_stamp(12.5), frame_id="odom", child_frame_id="base_link",
        pose_xyyaw=[1.0, -2.0, 0.5], twist_body=[0.0, 0.0, 0.0],
    )  # fmt: skip
    raw = serialize_message(msg)
    assert odometry_planar_pose(raw[:-8]) is None  # truncated
    assert odometry_planar_pose(b"\x00\x00" + raw[2:]) is None  # big-endian encapsulation
    sample = odometry_planar_sample(raw)
    assert (sample.stamp_s, sample.x_m, sample.y_m) == (12.5, 1.0, -2.0)
    assert sample.yaw_rad == pytest.approx(0.5)


names = st.lists(
    st.text(st.characters(codec="ascii", categories=("L", "N")), max_size=9), max_size=5
)


@given(
    stamp_s=st.floats(0.0, 2e9, allow_nan=False),
    frame_id=frame,
    joints=names,
    data=st.data(),
)
def test_joint_state_read_in_place_is_the_deserialized_one(stamp_s, frame_id, joints, data):
    from sensor_msgs.msg import JointState  # noqa: PLC0415

    from mecanum_kinematics.cdr import joint_state_fields  # noqa: PLC0415

    n = len(joints)
    msg = JointState(name=joints)
    msg.header.stamp = seconds_to_stamp(stamp_s)
    msg.header.frame_id = frame_id
    msg.position = data.draw(st.lists(finite, min_size=n, max_size=n))
    msg.velocity = data.draw(st.lists(finite, max_size=4))
    raw = serialize_message(msg)
    got = joint_state_fields(raw)
    assert got is not None
    assert got.stamp_s == msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    assert got.names == tuple(joints)
    assert got.positions == tuple(msg.position)
    assert got.velocities == tuple(msg.velocity)
    for cut in range(1, len(raw) - 3):  # truncated: refused, or what it holds read right
        assert joint_state_fields(raw[:-cut]) in (None, got)
