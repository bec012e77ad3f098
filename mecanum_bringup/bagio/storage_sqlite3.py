"""The sqlite3 storage of rosbag2: one topic's messages in one query."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np

from mecanum_bringup.bagio.messages import RawMessages, TopicInfo


def read_topic(path: Path, topic: str, msgtype: str) -> RawMessages:
    """Every message of ``topic`` in one ``.db3`` file, in bag-timestamp order.

    Raises:
        sqlite3.Error: The file is not a rosbag2 sqlite3 database.
    """
    uri = f"file:{path}?mode=ro"
    db = sqlite3.connect(uri, uri=True)
    try:
        # Rows in insertion order (no sort in SQL: the timestamp index would not help).
        rows = db.execute(
            "SELECT timestamp, data FROM messages"
            " WHERE topic_id IN (SELECT id FROM topics WHERE name = ?) ORDER BY id",
            (topic,),
        ).fetchall()
    finally:
        db.close()
    times = np.fromiter((r[0] for r in rows), dtype=np.int64, count=len(rows))
    order = np.argsort(times, kind="stable")
    if np.all(order == np.arange(order.size)):
        return RawMessages.from_list(msgtype, [r[1] for r in rows], times, source="sqlite3")
    return RawMessages.from_list(
        msgtype, [rows[i][1] for i in order], times[order], source="sqlite3"
    )


def list_topics(path: Path) -> dict[str, TopicInfo]:
    """Topics of one ``.db3`` file with their message counts (also of an unclosed bag).

    Raises:
        sqlite3.Error: The file is not a rosbag2 sqlite3 database.
    """
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        rows = db.execute(
            "SELECT topics.name, topics.type, COUNT(messages.id) FROM topics"
            " LEFT JOIN messages ON messages.topic_id = topics.id GROUP BY topics.id"
            " ORDER BY topics.id"
        ).fetchall()
    finally:
        db.close()
    return {name: TopicInfo(name, msgtype, int(count)) for name, msgtype, count in rows}
