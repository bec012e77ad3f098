"""The MCAP writer writes what rosbag2 Jazzy's MCAP plugin writes (bagio.writer_mcap, metadata).

The expected values are read from rosbag2's own sources (``../shared/vendor/ros2-jazzy/rosbag2``,
branch jazzy): ``rosbag2_storage_mcap/src/mcap_storage.cpp`` for the header, schemas, channels,
messages and the ``rosbag2`` metadata record, ``rosbag2_storage/src/rosbag2_storage/qos.cpp`` and
``include/rosbag2_storage/yaml.hpp`` for the QoS and metadata YAML. The bag is then read back
field by field with the ``mcap`` library (an independent implementation of the format).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest
import yaml
from helpers.bags import ODOM, STORE, odom_msg
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader

from mecanum_bringup.bagio.metadata import OfferedQos
from mecanum_bringup.recorder import BagSink, Storage

ROOT = Path(__file__).resolve().parents[2]


def _rosbag2_sources() -> Path:
    given = os.environ.get("MECANUM_VENDOR_DIR")
    candidates = [Path(given)] if given else []
    candidates += [p / "shared" / "vendor" for p in ROOT.parents]
    for vendor in candidates:
        if (vendor / "ros2-jazzy" / "rosbag2").is_dir():
            return vendor / "ros2-jazzy" / "rosbag2"
    msg = "rosbag2 jazzy sources not found beside the clone (../shared/vendor; MECANUM_VENDOR_DIR)"
    if os.environ.get("CI"):
        pytest.fail(msg)  # CI always has them: their absence there is a broken set-up
    pytest.skip(msg, allow_module_level=True)


RB2 = _rosbag2_sources()
MCAP_CPP = (RB2 / "rosbag2_storage_mcap/src/mcap_storage.cpp").read_text()
QOS_CPP = (RB2 / "rosbag2_storage/src/rosbag2_storage/qos.cpp").read_text()
YAML_HPP = (RB2 / "rosbag2_storage/include/rosbag2_storage/yaml.hpp").read_text()


def _encode_keys(source: str, signature: str) -> list[str]:
    """The ``node["key"]`` assignments, in order, of one ``encode`` function in rosbag2."""
    body = source[source.index(signature) :]
    body = body[: body.index("return node;")]
    return list(dict.fromkeys(re.findall(r'node\["(\w+)"\]\s*=', body)))  # if/else: once


QOS = OfferedQos(
    history="unknown",
    depth=0,
    reliability="reliable",
    durability="transient_local",
    deadline_ns=2_500_000_000,
)


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rb2") / "bag"
    sink = BagSink(path, storage=Storage.MCAP)
    sink.add_topic("/odom", ODOM, [QOS])
    sink.add_topic("/trajectory/status", "std_msgs/msg/String")
    for i in range(50):
        sink.write("/odom", 10 + i, bytes(STORE.serialize_cdr(odom_msg(i, i, 0, 0), ODOM)))
    status = STORE.types["std_msgs/msg/String"](data="{}")
    sink.write("/trajectory/status", 99, bytes(STORE.serialize_cdr(status, status.__msgtype__)))
    sink.close()
    return path


def test_header_chunks_and_messages_as_the_plugin_writes_them(bag):
    # mcap_storage.cpp: McapWriterOptions("ros2"), noChunkCRC, no compression, sequence 0.
    profile = re.search(r'mcap::McapWriterOptions\("(\w+)"\)', MCAP_CPP).group(1)
    assert "options.noChunkCRC = true;" in MCAP_CPP
    assert "options.compression = mcap::Compression::None;" in MCAP_CPP
    assert "mcap_msg.sequence = 0;" in MCAP_CPP
    with next(bag.glob("*.mcap")).open("rb") as file:
        reader = make_reader(file)
        header = reader.get_header()
        summary = reader.get_summary()
        messages = list(reader.iter_messages())
    assert header.profile == profile == "ros2"
    assert summary.chunk_indexes
    assert all(c.compression == "" for c in summary.chunk_indexes)
    assert all(m.sequence == 0 for _, _, m in messages)
    assert summary.statistics.message_count == 51
    assert summary.statistics.channel_message_counts == {1: 50, 2: 1}


def test_schemas_and_channels_as_the_plugin_writes_them(bag):
    # create_topic(): schema name = type, encoding = the definition's (ros2msg), data = text;
    # channel messageEncoding = serialization_format (cdr) and exactly two metadata keys.
    keys = re.findall(r'channel\.metadata\.emplace\(\s*"(\w+)"', MCAP_CPP)
    assert keys == ["offered_qos_profiles", "topic_type_hash"]
    assert "schema.name = datatype;" in MCAP_CPP
    with next(bag.glob("*.mcap")).open("rb") as file:
        summary = make_reader(file).get_summary()
    by_topic = {c.topic: c for c in summary.channels.values()}
    odom = by_topic["/odom"]
    schema = summary.schemas[odom.schema_id]
    definition, _ = STORE.generate_msgdef(ODOM, ros_version=2)
    assert (schema.name, schema.encoding, schema.data.decode()) == (ODOM, "ros2msg", definition)
    assert odom.message_encoding == "cdr"
    assert sorted(odom.metadata) == sorted(keys)
    assert odom.metadata["topic_type_hash"] == STORE.hash_rihs01(ODOM)
    assert odom.metadata["topic_type_hash"].startswith("RIHS01_")
    # serialize_rclcpp_qos_vector: YAML::Dump of the encode() node, keys in its order.
    qos_keys = _encode_keys(QOS_CPP, "Node convert<rclcpp::QoS>::encode")
    (profile,) = yaml.safe_load(odom.metadata["offered_qos_profiles"])
    assert list(profile) == qos_keys
    assert profile == {
        "history": "unknown",
        "depth": 0,
        "reliability": "reliable",
        "durability": "transient_local",
        "deadline": {"sec": 2, "nsec": 500_000_000},
        "lifespan": {"sec": 9223372036, "nsec": 854775807},
        "liveliness": "automatic",
        "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
        "avoid_ros_namespace_conventions": False,
    }
    assert by_topic["/trajectory/status"].metadata["offered_qos_profiles"] == "[]"


def test_rosbag2_metadata_record_and_metadata_yaml(bag):
    # update_metadata(): a Metadata record "rosbag2" with "serialized_metadata"; the BagMetadata
    # encode() keys in order, ros_distro among them; topics as TopicMetadata encode() (version 9:
    # offered_qos_profiles a YAML sequence, not a string).
    assert 'metadata.name = "rosbag2";' in MCAP_CPP
    assert '{{"serialized_metadata", serialized_metadata}}' in MCAP_CPP
    bag_keys = _encode_keys(YAML_HPP, "static Node encode(const rosbag2_storage::BagMetadata &")
    topic_keys = _encode_keys(
        YAML_HPP, "static Node encode(const rosbag2_storage::TopicMetadata & topic, int version)"
    )
    with next(bag.glob("*.mcap")).open("rb") as file:
        records = list(make_reader(file).iter_metadata())
    assert [r.name for r in records] == ["rosbag2"]
    serialized = yaml.safe_load(records[0].metadata["serialized_metadata"])
    on_disk = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    for info in (serialized, on_disk):
        assert list(info) == bag_keys
        assert info["version"] == 9
        assert info["ros_distro"] == "jazzy"
        assert info["storage_identifier"] == "mcap"
        assert info["relative_file_paths"] == ["bag_0.mcap"]
        assert info["message_count"] == 51
        topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
        odom = topics["/odom"]
        assert list(odom["topic_metadata"]) == topic_keys
        assert odom["message_count"] == 50
        assert odom["topic_metadata"]["offered_qos_profiles"] == [QOS.to_yaml_node()]
        assert odom["topic_metadata"]["type_description_hash"] == STORE.hash_rihs01(ODOM)
        assert topics["/trajectory/status"]["topic_metadata"]["offered_qos_profiles"] == []
    # rosbags (another rosbag2 reader) agrees
    with Reader(bag) as reader:
        assert reader.ros_distro == "jazzy"
        (odom_conn,) = [c for c in reader.connections if c.topic == "/odom"]
        (qos,) = odom_conn.ext.offered_qos_profiles
        assert (qos.durability.name, qos.deadline.sec, qos.deadline.nsec) == (
            "TRANSIENT_LOCAL",
            2,
            500_000_000,
        )


def test_round_trip_through_the_mcap_library(bag):
    with next(bag.glob("*.mcap")).open("rb") as file:
        reader = make_reader(file, decoder_factories=[DecoderFactory()])
        decoded = [
            (channel.topic, message.log_time, msg)
            for _, channel, message, msg in reader.iter_decoded_messages(log_time_order=True)
        ]
    odom = [(t, m) for topic, t, m in decoded if topic == "/odom"]
    assert [t for t, _ in odom] == list(range(10, 60))
    assert [m.pose.pose.position.x for _, m in odom] == [float(i) for i in range(50)]
    assert [m.header.stamp.nanosec for _, m in odom] == list(range(50))
    assert [m.data for topic, _, m in decoded if topic == "/trajectory/status"] == ["{}"]
