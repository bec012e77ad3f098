"""rosbag2's bag metadata and QoS profiles, written as rosbag2 Jazzy writes them.

``metadata.yaml`` (version 9), the MCAP ``rosbag2`` metadata record and each topic's
``offered_qos_profiles`` are YAML emitted by yaml-cpp in rosbag2 (see rosbag2_storage's
``yaml.hpp``, ``metadata_io.cpp`` and ``qos.cpp``, jazzy). :func:`dump_yaml` emits the same block
style: two-space indents, sequences indented under their key, ``""`` for empty strings, ``~`` for
an empty map, ``[]`` for an empty sequence.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

ROS_DISTRO = "jazzy"
METADATA_VERSION = 9
SERIALIZATION_FORMAT = "cdr"
#: rmw's RMW_DURATION_INFINITE as rosbag2 writes it (sec, nsec).
INFINITE_NS = 9_223_372_036_854_775_807


@dataclass(frozen=True)
class OfferedQos:
    """The QoS profile of one publisher, as rosbag2 stores it (rmw policy names).

    Attributes:
        history: ``keep_last``, ``keep_all``, ``system_default`` or ``unknown``.
        depth: History depth.
        reliability: ``reliable``, ``best_effort``, ``system_default``, ``best_available`` or
            ``unknown``.
        durability: ``volatile``, ``transient_local``, ``system_default``, ``best_available`` or
            ``unknown``.
        deadline_ns: Deadline, ns (``INFINITE_NS``: none).
        lifespan_ns: Lifespan, ns.
        liveliness: ``automatic``, ``manual_by_topic``, ``system_default``, ``best_available`` or
            ``unknown``.
        liveliness_lease_duration_ns: Lease duration, ns.
        avoid_ros_namespace_conventions: As in rmw.
    """

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def to_yaml_node(self) -> dict[str, Any]:
        """The profile as rosbag2's ``convert<rclcpp::QoS>::encode`` (version 9) builds it."""

        def duration(ns: int) -> dict[str, int]:
            return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": duration(self.deadline_ns),
            "lifespan": duration(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": duration(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }

    @classmethod
    def from_yaml_node(cls, node: Mapping[str, Any]) -> OfferedQos:
        """The inverse of :meth:`to_yaml_node`.

        Raises:
            KeyError, TypeError, ValueError: The node is not a version-9 QoS profile.
        """

        def ns(value: Mapping[str, Any]) -> int:
            return int(value["sec"]) * 1_000_000_000 + int(value["nsec"])

        return cls(
            history=str(node["history"]),
            depth=int(node["depth"]),
            reliability=str(node["reliability"]),
            durability=str(node["durability"]),
            deadline_ns=ns(node["deadline"]),
            lifespan_ns=ns(node["lifespan"]),
            liveliness=str(node["liveliness"]),
            liveliness_lease_duration_ns=ns(node["liveliness_lease_duration"]),
            avoid_ros_namespace_conventions=bool(node["avoid_ros_namespace_conventions"]),
        )


def serialize_qos_profiles(profiles: Sequence[OfferedQos]) -> str:
    """rosbag2's ``serialize_rclcpp_qos_vector`` (version 9): the MCAP channel and sqlite3 text."""
    return dump_yaml([p.to_yaml_node() for p in profiles]).rstrip("\n")


def parse_qos_profiles(text: str) -> tuple[OfferedQos, ...]:
    """The profiles of a serialized ``offered_qos_profiles`` (empty text: none).

    Raises:
        ValueError: The text is not a list of version-9 profiles.
    """
    if not text.strip():
        return ()
    try:
        nodes = yaml.safe_load(text)
        return tuple(OfferedQos.from_yaml_node(n) for n in nodes or [])
    except (yaml.YAMLError, KeyError, TypeError) as err:
        msg = f"not a list of QoS profiles: {err}"
        raise ValueError(msg) from err


@dataclass(frozen=True)
class TopicRecord:
    """One topic of a bag's metadata.

    Attributes:
        name: Topic name.
        msgtype: Message type.
        message_count: Messages in the bag.
        offered_qos_profiles: The publishers' QoS profiles.
        type_description_hash: ``RIHS01_...`` of the type.
    """

    name: str
    msgtype: str
    message_count: int
    offered_qos_profiles: tuple[OfferedQos, ...] = ()
    type_description_hash: str = ""


@dataclass(frozen=True)
class BagMetadata:
    """What ``metadata.yaml`` says (version 9).

    Attributes:
        storage_identifier: ``mcap`` or ``sqlite3``.
        relative_file_paths: The storage files, relative to the bag directory.
        starting_time_ns: Earliest message bag time, ns since the epoch.
        duration_ns: Latest minus earliest bag time, ns.
        topics: The topics with their counts.
        file_message_counts: Messages per file (same order as the paths).
        file_starting_times_ns: Earliest bag time per file, ns.
        file_durations_ns: Bag-time span per file, ns.
        custom_data: rosbag2's ``custom_data`` map.
    """

    storage_identifier: str
    relative_file_paths: tuple[str, ...]
    starting_time_ns: int
    duration_ns: int
    topics: tuple[TopicRecord, ...]
    file_message_counts: tuple[int, ...] = ()
    file_starting_times_ns: tuple[int, ...] = ()
    file_durations_ns: tuple[int, ...] = ()
    custom_data: Mapping[str, str] = field(default_factory=dict)

    @property
    def message_count(self) -> int:
        """Messages in the bag."""
        return sum(t.message_count for t in self.topics)

    def to_yaml_node(self) -> dict[str, Any]:
        """rosbag2's ``convert<BagMetadata>::encode``."""
        files = [
            {
                "path": path,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
            for path, start, duration, count in zip(
                self.relative_file_paths,
                self.file_starting_times_ns or (self.starting_time_ns,),
                self.file_durations_ns or (self.duration_ns,),
                self.file_message_counts or (self.message_count,),
                strict=False,
            )
        ]
        return {
            "version": METADATA_VERSION,
            "storage_identifier": self.storage_identifier,
            "duration": {"nanoseconds": self.duration_ns},
            "starting_time": {"nanoseconds_since_epoch": self.starting_time_ns},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.msgtype,
                        "serialization_format": SERIALIZATION_FORMAT,
                        "offered_qos_profiles": [q.to_yaml_node() for q in t.offered_qos_profiles],
                        "type_description_hash": t.type_description_hash,
                    },
                    "message_count": t.message_count,
                }
                for t in self.topics
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": list(self.relative_file_paths),
            "files": files,
            "custom_data": dict(self.custom_data) or None,
            "ros_distro": ROS_DISTRO,
        }

    def serialized(self) -> str:
        """rosbag2's ``serialize_metadata`` (the MCAP ``rosbag2`` record and sqlite3 table)."""
        return dump_yaml(self.to_yaml_node()).rstrip("\n")

    def write(self, bag_dir: Path) -> Path:
        """Write ``bag_dir/metadata.yaml`` as rosbag2's ``MetadataIo::write_metadata`` does."""
        path = bag_dir / "metadata.yaml"
        tmp = path.with_suffix(".yaml.tmp")
        tmp.write_text(dump_yaml({"rosbag2_bagfile_information": self.to_yaml_node()}))
        tmp.replace(path)
        return path


# --- a yaml-cpp style block emitter ------------------------------------------------------------


def _scalar(value: object) -> str:
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return str(value)
    text = str(value)
    if text == "":
        return '""'
    plain = yaml.safe_load(text) if _may_be_plain(text) else None
    if isinstance(plain, str) and plain == text:
        return text
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _may_be_plain(text: str) -> bool:
    return not (
        text[0] in "!&*-?{}[],#|>@`\"'%: " or text[-1] == " " or ": " in text or " #" in text
    ) or (text[0] == "-" and len(text) > 1 and text[1] != " " and not text[1].isdigit())


def _emit(value: object, indent: int, lines: list[str], prefix: str) -> None:
    """Append ``value`` whose first line starts with ``prefix`` (a key or ``- `` marker)."""
    pad = " " * indent
    if isinstance(value, Mapping):
        if not value:
            lines.append(f"{prefix}{{}}" if prefix else "{}")
            return
        first = True
        for key, item in value.items():
            head = prefix if first else pad
            first = False
            _emit_keyed(str(key), item, indent, lines, head)
        return
    if isinstance(value, (list, tuple)):
        if not value:
            lines.append(f"{prefix}[]")
            return
        first = True
        for item in value:
            head = prefix if first else pad
            first = False
            _emit(item, indent + 2, lines, head + "- ")
        return
    lines.append(prefix + _scalar(value))


def _emit_keyed(key: str, item: object, indent: int, lines: list[str], head: str) -> None:
    pad = " " * indent
    if (isinstance(item, Mapping) and item) or (isinstance(item, (list, tuple)) and item):
        lines.append(f"{head}{key}:")
        _emit(item, indent + 2, lines, pad + "  ")
    else:
        _emit(item, indent, lines, f"{head}{key}: ")


def dump_yaml(value: object) -> str:
    """``value`` (maps, sequences, scalars) as yaml-cpp's emitter writes it, with a newline."""
    lines: list[str] = []
    _emit(value, 0, lines, "")
    return "\n".join(lines) + "\n"
