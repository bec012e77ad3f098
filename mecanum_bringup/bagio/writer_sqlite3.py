"""A sqlite3 writer for rosbag2 bags (schema version 4, as rosbag2 Jazzy's sqlite3 plugin).

Crash-safe: the database runs in WAL mode and :meth:`Sqlite3Writer.flush` commits (the recorder
calls it at least every half second), so a kill loses only the open transaction. At close the
WAL is checkpointed into the ``.db3`` file and the journal mode set back, so a closed bag is one
file, as rosbag2 leaves it.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

from mecanum_bringup.bagio.metadata import ROS_DISTRO, BagMetadata, serialize_qos_profiles
from mecanum_bringup.bagio.writer_mcap import TopicSpec

SCHEMA_VERSION = 4

_SCHEMA = f"""
CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER NOT NULL,
  metadata TEXT NOT NULL);
CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
  serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL,
  type_description_hash TEXT NOT NULL);
CREATE TABLE message_definitions(id INTEGER PRIMARY KEY, topic_type TEXT NOT NULL,
  encoding TEXT NOT NULL, encoded_message_definition TEXT NOT NULL,
  type_description_hash TEXT NOT NULL);
CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
  timestamp INTEGER NOT NULL, data BLOB NOT NULL);
CREATE INDEX timestamp_idx ON messages (timestamp ASC);
INSERT INTO schema(schema_version, ros_distro) VALUES ({SCHEMA_VERSION}, '{ROS_DISTRO}');
"""


class Sqlite3Writer:
    """Writes one ``.db3`` file of a rosbag2 bag (not thread-safe: the caller locks).

    Raises:
        sqlite3.Error, OSError: The database cannot be created.
    """

    def __init__(self, path: Path) -> None:
        if path.exists():
            msg = f"{path} exists already"
            raise FileExistsError(msg)
        self.path = path
        self._db = sqlite3.connect(str(path), check_same_thread=False)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.executescript(_SCHEMA)
        self._db.commit()
        self._types: set[str] = set()
        self._topics = 0
        self._closed = False

    def add_channel(self, topic: TopicSpec) -> int:
        """Register a topic (and its type's definition, once); returns the topic id."""
        if topic.msgtype not in self._types:
            self._types.add(topic.msgtype)
            self._db.execute(
                "INSERT INTO message_definitions (topic_type, encoding,"
                " encoded_message_definition, type_description_hash) VALUES (?, ?, ?, ?)",
                (topic.msgtype, topic.encoding, topic.message_definition, topic.type_hash),
            )
        self._topics += 1
        self._db.execute(
            "INSERT INTO topics VALUES (?, ?, ?, ?, ?, ?)",
            (
                self._topics,
                topic.name,
                topic.msgtype,
                "cdr",
                serialize_qos_profiles(topic.offered_qos_profiles),
                topic.type_hash,
            ),
        )
        self._db.commit()  # the topic is on disk before its first message
        return self._topics

    def write(self, channel_id: int, log_time_ns: int, data: bytes, publish_time_ns: int) -> None:
        """Insert one serialized message (committed by the next :meth:`flush`)."""
        del publish_time_ns  # schema 4 has no publish time column
        self._db.execute(
            "INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)",
            (channel_id, log_time_ns, data),
        )

    def flush(self) -> None:
        """Commit what was written."""
        if not self._closed:
            self._db.commit()

    def sync(self) -> None:
        """Nothing more to do: a WAL commit survives the process."""

    def close(self, metadata: BagMetadata | None = None) -> None:
        """Store the bag metadata, commit, fold the WAL into the file and close."""
        if self._closed:
            return
        if metadata is not None:
            self._db.execute(
                "INSERT INTO metadata (metadata_version, metadata) VALUES (?, ?)",
                (9, metadata.serialized()),
            )
        self._db.commit()
        self._db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        self._db.execute("PRAGMA journal_mode=DELETE")
        self._db.close()
        self._closed = True

    def abort(self) -> None:
        """Close without the metadata (what a kill leaves, minus the open transaction)."""
        if not self._closed:
            self._db.close()
            self._closed = True
