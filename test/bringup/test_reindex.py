"""Unclosed and cut bags: read up to the cut, and repaired by reindex (bagio.reindex)."""

from __future__ import annotations

import random
import shutil
import struct
from pathlib import Path

import pytest
from helpers.bags import ODOM, STORE, independent_messages, odom_msg, odom_x
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from mecanum_bringup import bagio
from mecanum_bringup.bagio import storage_mcap
from mecanum_bringup.bagio.reindex import reindex
from mecanum_bringup.errors import BagError
from mecanum_bringup.recorder import BagSink, Storage

N = 3000


def _killed_bag(path: Path, storage: Storage, *, chunk_size: int = 16 * 1024) -> Path:
    """A bag whose recorder 'died' after N messages: flushed, never closed."""
    sink = BagSink(path, storage=storage, flush_period_s=3600.0)
    if storage is Storage.MCAP:
        sink._writer._chunk_size = chunk_size
    sink.add_topic("/odom", ODOM)
    sink.add_topic("/status", "std_msgs/msg/String")
    for i in range(N):
        sink.write("/odom", 1_000 + i, bytes(STORE.serialize_cdr(odom_msg(i, i, 0, 0), ODOM)))
        if i % 100 == 0:
            status = STORE.types["std_msgs/msg/String"](data=f"{i}")
            sink.write("/status", 1_000 + i, bytes(STORE.serialize_cdr(status, status.__msgtype__)))
    sink.flush()
    sink._writer.abort()
    sink._closed = True
    return path


def _mcap_file(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


def _xs(bag: Path) -> list[float]:
    return [odom_x(d) for _, d in independent_messages(bag).get("/odom", [])]


@pytest.mark.parametrize("storage", [Storage.MCAP, Storage.SQLITE3])
def test_reindex_makes_a_killed_bag_readable_by_rosbags_and_mcap(tmp_path, storage):
    bag = _killed_bag(tmp_path / "bag", storage)
    with pytest.raises(Exception):  # noqa: B017 (rosbags refuses it, whatever the type)
        Reader(bag).open()
    report = reindex(bag)
    assert report.counts == {"/odom": N, "/status": N // 100}
    with Reader(bag) as reader:
        assert reader.message_count == N + N // 100
        assert reader.ros_distro == "jazzy"
    with bagio.open_bag(bag) as opened:
        assert opened.warnings == ()
        assert bagio.decode_odometry(bagio.read_raw(opened, "/odom")).position[-1, 0] == N - 1
    if storage is Storage.MCAP:
        assert report.rewritten == (_mcap_file(bag),)
        with _mcap_file(bag).open("rb") as file:
            reader = make_reader(file)
            assert reader.get_summary().statistics.message_count == N + N // 100
            assert sum(1 for _ in reader.iter_messages(topics=["/odom"])) == N


def test_truncated_last_chunk_is_recovered_up_to_the_cut(tmp_path):
    bag = _killed_bag(tmp_path / "bag", Storage.MCAP)
    mcap = _mcap_file(bag)
    data = mcap.read_bytes()
    chunks = [
        start - 9
        for op, start, _ in storage_mcap.records(data, 8, len(data))
        if op == storage_mcap.OP_CHUNK
    ]
    last = chunks[-1]
    (length,) = struct.unpack_from("<Q", data, last + 1)
    cut = last + 9 + length // 2  # half of the last chunk is on disk
    mcap.write_bytes(data[:cut])
    whole_before = len(_xs(bag))  # the independent reader stops at the cut chunk
    report = reindex(bag)
    recovered = report.counts["/odom"]
    # Every complete message record before the cut, including those in the cut chunk.
    assert whole_before < recovered < N
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == "/odom"]
        xs = [odom_x(bytes(d)) for _, _, d in reader.messages(connections=conns)]
    assert xs == [float(i) for i in range(recovered)]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_file_cut_at_random_offsets_is_recovered_up_to_the_cut(tmp_path, seed):
    rng = random.Random(seed)
    source = _killed_bag(tmp_path / "source", Storage.MCAP)
    size = _mcap_file(source).stat().st_size
    for k in range(4):
        bag = tmp_path / f"cut{k}"
        shutil.copytree(source, bag)
        cut = rng.randrange(200, size)
        data = _mcap_file(bag).read_bytes()[:cut]
        _mcap_file(bag).write_bytes(data)
        # What the cut leaves: every message record that ends before the cut.
        expected = sum(1 for m in storage_mcap.scan(_mcap_file(bag)).messages if m.channel_id == 1)
        assert expected >= len(_xs(bag))  # at least what the mcap library reads
        report = reindex(bag)
        assert report.counts.get("/odom", 0) == expected
        with bagio.open_bag(bag) as opened:
            raw = bagio.read_raw(opened, "/odom")
        assert [odom_x(raw.message(i)) for i in range(len(raw))] == [
            float(i) for i in range(expected)
        ]


def test_unclosed_bag_is_analysable_with_a_warning(tmp_path):
    bag = _killed_bag(tmp_path / "bag", Storage.MCAP)
    with bagio.open_bag(bag) as opened:
        (warning,) = opened.warnings
        raw = bagio.read_raw(opened, "/odom")
    assert "not closed" in warning
    assert f"mecanum_record --reindex {bag}" in warning
    assert (raw.source, len(raw)) == ("mcap-scan", N)


def test_nothing_recoverable_is_a_bag_error(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BagError, match=r"no \.mcap or \.db3"):
        reindex(empty)
    header_only = tmp_path / "header_only"
    BagSink(header_only)._writer.abort()
    with pytest.raises(BagError, match="nothing recoverable"):
        reindex(header_only)
