"""Bag to arrays: :func:`analyze_bag` reads the topics it needs and hands them to the alignment.

Reads ``/trajectory/reference`` (the desired pose, ``nav_msgs/Odometry``), the actual pose
(``/ground_truth/odom`` when the bag has it, else ``/odom``), ``/trajectory/status`` and
``/cmd_vel``; with both ``/odom`` and ``/ground_truth/odom``, also the NEES of ``/odom``'s
covariance against the truth. A bag left unclosed by a killed recorder is read as far as it is
on disk, with a warning in the result.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from mecanum_bringup import bagio
from mecanum_bringup.analysis.alignment import CommandSamples, align_and_measure
from mecanum_bringup.analysis.consistency import NeesSeries, odometry_nees
from mecanum_bringup.analysis.result import (
    ACTUAL_TOPICS,
    COMMAND_TOPIC,
    REFERENCE_TOPIC,
    STATUS_TOPIC,
    BagAnalysis,
)
from mecanum_bringup.errors import AnalysisError, BagError


def analyze_bag(
    path: Path | str,
    *,
    actual_topic: str | None = None,
    reference_topic: str | None = None,
    namespace: str | None = None,
) -> BagAnalysis:
    """Analyse one bag.

    Args:
        path: rosbag2 directory (or a bare ``.mcap``/``.db3`` file).
        actual_topic: Topic of the actual pose; default ``<ns>/ground_truth/odom`` when the bag
            has messages on it, else ``<ns>/odom``.
        reference_topic: Topic of the desired pose (default ``<ns>/trajectory/reference``).
        namespace: The robot's namespace (``/r1``); None: the bag's, found from its topics (a
            bag of one namespaced robot holds ``/r1/trajectory/reference``).

    Returns:
        The aligned samples and metrics.

    Raises:
        BagError: The bag is missing, empty, damaged, or lacks a needed topic.
        AnalysisError: The reference and actual poses do not overlap in time.
    """
    path = Path(path)
    try:
        return _analyze(path, actual_topic, reference_topic, namespace)
    except (BagError, AnalysisError) as err:
        msg = f"{path}: {err}"
        raise type(err)(msg) from err
    except ValueError as err:  # e.g. non-finite poses refused by the metrics
        msg = f"{path}: {err}"
        raise AnalysisError(msg) from err


def bag_namespace(topics: Mapping[str, bagio.TopicInfo]) -> str:
    """The namespace of the robot a bag recorded: ``""``, or ``/r1`` for ``/r1/trajectory/...``.

    Raises:
        BagError: The bag holds the trajectory of several namespaces (name one).
    """
    if REFERENCE_TOPIC in topics:
        return ""
    prefixes = sorted(t[: -len(REFERENCE_TOPIC)] for t in topics if t.endswith(REFERENCE_TOPIC))
    if len(prefixes) > 1:
        msg = f"the bag holds several robots ({', '.join(prefixes)}): name one with --namespace"
        raise BagError(msg)
    return prefixes[0] if prefixes else ""


def _analyze(
    path: Path, actual_topic: str | None, reference_topic: str | None, namespace: str | None
) -> BagAnalysis:
    with bagio.open_bag(path) as reader:
        topics = bagio.list_topics(reader)
        if sum(t.count for t in topics.values()) == 0:
            msg = "bag is empty (no messages)"
            raise BagError(msg)
        ns = bag_namespace(topics) if namespace is None else "/" + namespace.strip("/")
        ns = "" if ns == "/" else ns
        reference_topic = reference_topic or ns + REFERENCE_TOPIC
        actual_topic = actual_topic or _default_actual(topics, ns)
        for topic in (reference_topic, actual_topic):
            info = topics.get(topic)
            if info is None or info.count == 0:
                have = ", ".join(sorted(t for t, i in topics.items() if i.count)) or "none"
                msg = f"no messages on {topic} (topics with messages: {have})"
                raise BagError(msg)
            if info.msgtype != bagio.ODOMETRY_TYPE:
                msg = f"{topic} is {info.msgtype}, expected {bagio.ODOMETRY_TYPE}"
                raise BagError(msg)
        reference = bagio.decode_odometry(bagio.read_raw(reader, reference_topic))
        actual = bagio.decode_odometry(bagio.read_raw(reader, actual_topic))
        nees = _odom_nees(reader, topics, actual_topic, actual, ns)
        status = _read_status(reader, topics, ns + STATUS_TOPIC)
        command_raw = _read_commands(reader, topics, ns + COMMAND_TOPIC)
        warnings = reader.warnings
    result = align_and_measure(
        path,
        reference_topic=reference_topic,
        actual_topic=actual_topic,
        reference=reference,
        actual=actual,
        status=status,
        command_raw=command_raw,
        warnings=warnings,
    )
    if nees is None:
        return result
    return replace(result, odom_nees_t_s=nees.t_s - result.t0_s, odom_nees=nees.nees)


def _odom_nees(
    reader: bagio.Bag,
    topics: Mapping[str, bagio.TopicInfo],
    actual_topic: str,
    actual: bagio.OdometryArrays,
    namespace: str,
) -> NeesSeries | None:
    """NEES of ``/odom`` against ``/ground_truth/odom`` when the bag has both, else None."""
    truth_topic, odom_topic = (namespace + topic for topic in ACTUAL_TOPICS)
    decoded = {actual_topic: actual}
    for topic in (truth_topic, odom_topic):
        info = topics.get(topic)
        if info is None or info.count == 0 or info.msgtype != bagio.ODOMETRY_TYPE:
            return None
        if topic not in decoded:
            decoded[topic] = bagio.decode_odometry(bagio.read_raw(reader, topic))
    series = odometry_nees(decoded[odom_topic], decoded[truth_topic])
    return series if series.nees.size else None


def _default_actual(topics: Mapping[str, bagio.TopicInfo], namespace: str) -> str:
    for topic in ACTUAL_TOPICS:
        info = topics.get(namespace + topic)
        if info is not None and info.count > 0:
            return namespace + topic
    return namespace + ACTUAL_TOPICS[-1]


def _read_status(
    reader: bagio.Bag, topics: Mapping[str, bagio.TopicInfo], status_topic: str
) -> list[tuple[float, dict[str, Any]]]:
    """(bag time s, JSON object) of every parseable status message."""
    info = topics.get(status_topic)
    if info is None or info.count == 0 or info.msgtype != "std_msgs/msg/String":
        return []
    raw = bagio.read_raw(reader, status_topic)
    out: list[tuple[float, dict[str, Any]]] = []
    for t_ns, text in zip(raw.log_time_ns, bagio.decode_strings(raw), strict=True):
        try:
            obj = json.loads(text)
        except (ValueError, TypeError):
            continue
        if isinstance(obj, dict):
            out.append((float(t_ns) * 1e-9, obj))
    return out


def _read_commands(
    reader: bagio.Bag, topics: Mapping[str, bagio.TopicInfo], command_topic: str
) -> CommandSamples | None:
    """Header stamps (s), bag times (s) and twists (M, 3) of ``/cmd_vel``.

    A plain Twist has no header: its stamps are its bag times.
    """
    info = topics.get(command_topic)
    if info is None or info.count == 0:
        return None
    if info.msgtype not in ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped"):
        return None
    raw = bagio.read_raw(reader, command_topic)
    msgs = bagio.deserialize_all(raw)
    bag_times = raw.log_time_ns.astype(np.float64) * 1e-9
    stamps = bag_times.copy()
    twist = np.zeros((len(msgs), 3))
    for i, m in enumerate(msgs):
        if hasattr(m, "twist"):
            stamps[i] = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
            m = m.twist  # noqa: PLW2901 (TwistStamped -> Twist)
        twist[i] = (m.linear.x, m.linear.y, m.angular.z)
    return CommandSamples(stamps, bag_times, twist)
