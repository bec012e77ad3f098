"""Fast, ROS-free reading of rosbag2 bags: raw messages in one buffer, vectorised CDR decoding.

Reading a bag one Python object per message costs a few microseconds per message in the reader
and about ten more in the deserializer. An hour at 100 Hz is 360 000 odometry messages, so this
package avoids both:

- :mod:`~mecanum_bringup.bagio.messages`: :class:`RawMessages` (every message of a topic in one
  buffer with offset arrays), the Jazzy typestore and the slow per-message decoder;
- :mod:`~mecanum_bringup.bagio.storage_mcap`, :mod:`~mecanum_bringup.bagio.storage_sqlite3`: one
  module per storage backend (MCAP: chunk indexes sliced without a per-message loop, and a
  record scanner for unclosed files; sqlite3: one query);
- :mod:`~mecanum_bringup.bagio.reader`: :func:`open_bag` and :func:`read_raw`, the fast readers
  behind one guarded adapter that falls back to ``rosbags``' public reader;
- :mod:`~mecanum_bringup.bagio.odometry_cdr`: the vectorised ``nav_msgs/Odometry`` codec.
"""

from __future__ import annotations

from mecanum_bringup.bagio.messages import (
    ODOMETRY_TYPE,
    RawMessages,
    TopicInfo,
    decode_strings,
    deserialize_all,
    gather_bytes,
    typestore,
)
from mecanum_bringup.bagio.odometry_cdr import OdometryArrays, decode_odometry, encode_odometry
from mecanum_bringup.bagio.reader import Bag, list_topics, open_bag, read_raw
from mecanum_kinematics.cdr import OdometryLayout

__all__ = [
    "ODOMETRY_TYPE",
    "Bag",
    "OdometryArrays",
    "OdometryLayout",
    "RawMessages",
    "TopicInfo",
    "decode_odometry",
    "decode_strings",
    "deserialize_all",
    "encode_odometry",
    "gather_bytes",
    "list_topics",
    "open_bag",
    "read_raw",
    "typestore",
]
