"""The shipped Fast DDS profile: a valid file, put in force unless the user chose one."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from mecanum_description.dds import PROFILE_FILE, profile_environment, use_profile

NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


def test_profile_shortens_the_heartbeat_of_every_writer_and_the_answers_of_every_reader():
    root = ET.parse(PROFILE_FILE).getroot()
    writer = root.find(f"{NS}profiles/{NS}data_writer")
    reader = root.find(f"{NS}profiles/{NS}data_reader")
    assert writer is not None and writer.get("is_default_profile") == "true"
    assert reader is not None and reader.get("is_default_profile") == "true"

    def seconds(parent: ET.Element, name: str) -> float:
        node = parent.find(f"{NS}times/{NS}{name}")
        assert node is not None, name
        return int(node.findtext(f"{NS}sec", "0")) + int(node.findtext(f"{NS}nanosec", "0")) * 1e-9

    assert seconds(writer, "heartbeatPeriod") == 0.05  # Fast DDS's default: 3 s
    assert seconds(writer, "nackResponseDelay") <= 0.005
    assert seconds(reader, "heartbeatResponseDelay") <= 0.005
    # No QoS and no transport: those come from the contract and the environment.
    assert root.find(f"{NS}profiles/{NS}participant") is None
    assert writer.find(f"{NS}qos") is None and reader.find(f"{NS}qos") is None


def test_the_profile_is_used_unless_the_user_set_a_profile_file():
    env: dict[str, str] = {}
    assert use_profile(env) == str(PROFILE_FILE)
    assert env == {"FASTRTPS_DEFAULT_PROFILES_FILE": str(PROFILE_FILE)}
    for variable in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        mine = {variable: "/home/me/dds.xml"}
        assert use_profile(mine) == "/home/me/dds.xml"
        assert mine == {variable: "/home/me/dds.xml"}  # left as the user set it
        assert profile_environment(mine) == {}
    assert profile_environment({}) == {"FASTRTPS_DEFAULT_PROFILES_FILE": str(PROFILE_FILE)}
