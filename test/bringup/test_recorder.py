"""The pure recorder: BagSink writes rosbag2 bags; the QoS choice (mecanum_bringup.recorder)."""

from __future__ import annotations

import pytest
from helpers.bags import read_back
from rosbags.typesys import Stores, get_typestore

from mecanum_bringup.errors import RecorderError
from mecanum_bringup.recorder import BagSink, QosChoice, Storage, choose_qos

STORE = get_typestore(Stores.ROS2_JAZZY)


# --- pure part ------------------------------------------------------------------------------


@pytest.mark.parametrize("storage", [Storage.MCAP, Storage.SQLITE3])
def test_bag_sink_round_trip_with_version_9_metadata(tmp_path, storage):
    sink = BagSink(tmp_path / "bag", storage=storage)
    sink.add_topic("/trajectory/status", "std_msgs/msg/String")
    sink.add_topic("/trajectory/status", "std_msgs/msg/String")  # once only
    for i in range(5):
        msg = STORE.types["std_msgs/msg/String"](data=f"m{i}")
        sink.write(
            "/trajectory/status", 10 + i, bytes(STORE.serialize_cdr(msg, "std_msgs/msg/String"))
        )
    assert sink.close() == {"/trajectory/status": 5}
    assert sink.close() == {"/trajectory/status": 5}  # twice is fine
    sink.write("/trajectory/status", 99, b"ignored after close")
    back = read_back(tmp_path / "bag")
    assert [m.data for m in back["/trajectory/status"]] == [f"m{i}" for i in range(5)]
    assert back["__hashes__"][0]["/trajectory/status"].startswith("RIHS01_")
    metadata = (tmp_path / "bag" / "metadata.yaml").read_text()
    assert "version: 9" in metadata
    assert f"storage_identifier: {storage.value}" in metadata


def test_bag_sink_refuses_unknown_types_and_existing_paths(tmp_path):
    sink = BagSink(tmp_path / "bag")
    with pytest.raises(RecorderError, match="unknown to the ROS 2 Jazzy typestore"):
        sink.add_topic("/x", "my_msgs/msg/Nothing")
    sink.close()
    with pytest.raises(RecorderError, match="cannot create bag"):
        BagSink(tmp_path / "bag")


def test_qos_matches_every_publisher():
    assert choose_qos("/odom", [(True, False)]) == QosChoice(reliable=True, transient_local=False)
    assert choose_qos("/odom", [(True, False), (False, False)]).reliable is False
    assert choose_qos("/trajectory/path", [(True, True)]).transient_local is True
    assert choose_qos("/trajectory/path", [(True, True), (True, False)]).transient_local is False
