"""Opening a bag and reading one topic: the fast readers behind one guarded adapter.

:func:`open_bag` opens a bag with the ``rosbags`` reader first, so its checks of metadata,
footers and indexes apply; its errors become one-line :class:`~mecanum_bringup.errors.BagError`
messages. :func:`read_raw` then takes the fast path of :func:`_fast_read`, the one place that
reads storage files without ``rosbags``: it uses only what rosbag2 itself writes (the file list
and compression mode in ``metadata.yaml``) and this package's own MCAP and sqlite3 readers.
Whatever that path does not handle (per-message compression, an MCAP file without indexes or
with an unknown compression, a storage plugin other than MCAP and sqlite3, a ``metadata.yaml``
field missing) is read with ``rosbags``' public API (``Reader.messages``) instead, with the same
result.
"""

from __future__ import annotations

import sqlite3
import struct
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from rosbags.rosbag2 import Reader

from mecanum_bringup.bagio import storage_mcap, storage_sqlite3
from mecanum_bringup.bagio.messages import RawMessages, TopicInfo, merge
from mecanum_bringup.bagio.reindex import STORAGE_SUFFIXES, Recovered, recover
from mecanum_bringup.errors import BagError

_SUFFIX_STORAGE = {".mcap": "mcap", ".db3": "sqlite3"}


@dataclass
class Bag:
    """An open bag.

    Attributes:
        path: The bag directory (or bare storage file) as given.
        reader: The open ``rosbags`` reader (None for a bag that was never closed).
        recovered: What is on disk of a bag that was never closed (None for a closed bag).
        warnings: One-line notes about the bag for the user.
    """

    path: Path
    reader: Reader | None
    recovered: Recovered | None = None
    warnings: tuple[str, ...] = ()
    _layout: tuple[str, tuple[Path, ...], str] | None = field(default=None, repr=False)

    def topics(self) -> dict[str, TopicInfo]:
        """Topics by name (a topic with several connections is summed)."""
        if self.recovered is not None:
            rec = self.recovered
            return {
                name: TopicInfo(name, rec.topic_spec(name).msgtype, count)
                for name, count in rec.counts().items()
            }
        if self.reader is None:
            return {}
        topics: dict[str, TopicInfo] = {}
        for conn in self.reader.connections:
            old = topics.get(conn.topic)
            count = conn.msgcount + (old.count if old else 0)
            topics[conn.topic] = TopicInfo(conn.topic, conn.msgtype, count)
        return topics

    def read_raw(self, topic: str) -> RawMessages:
        """Every serialized message of ``topic``, in bag-timestamp order.

        Raises:
            BagError: The topic is not in the bag, or the bag's data is damaged.
        """
        if self.recovered is not None:
            if topic not in self.recovered.counts():
                msg = f"no topic {topic}"
                raise BagError(msg)
            return self.recovered.raw(topic)
        connections = [] if self.reader is None else self.reader.connections
        connections = [c for c in connections if c.topic == topic]
        if not connections or self.reader is None:
            msg = f"no topic {topic}"
            raise BagError(msg)
        msgtype = connections[0].msgtype
        try:
            fast = _fast_read(self, topic, msgtype)
            if fast is not None:
                return fast
            messages: list[bytes] = []
            times: list[int] = []
            for _, timestamp, data in self.reader.messages(connections=connections):
                messages.append(bytes(data))
                times.append(timestamp)
        except (OSError, ValueError, IndexError, struct.error, sqlite3.Error) as err:
            msg = f"cannot read {topic} ({' '.join(str(err).split())})"
            raise BagError(msg) from err
        except Exception as err:  # rosbags raises several types for damaged data
            if isinstance(err, BagError):
                raise
            msg = f"cannot read {topic} ({type(err).__name__}: {err})"
            raise BagError(msg) from err
        return RawMessages.from_list(msgtype, messages, times, source="rosbags")


def _storage_layout(bag: Bag) -> tuple[str, tuple[Path, ...], str] | None:
    """(storage id, files, compression mode) from what rosbag2 writes, or None if unknown."""
    if bag._layout is not None:
        return bag._layout
    path = bag.path
    layout: tuple[str, tuple[Path, ...], str] | None = None
    if path.is_file():
        storage = _SUFFIX_STORAGE.get(path.suffix)
        layout = None if storage is None else (storage, (path,), "")
    else:
        try:
            info = yaml.safe_load((path / "metadata.yaml").read_text())[
                "rosbag2_bagfile_information"
            ]
            files = tuple(path / Path(str(f)).name for f in info["relative_file_paths"])
            layout = (str(info["storage_identifier"]), files, str(info.get("compression_mode", "")))
        except (OSError, yaml.YAMLError, KeyError, TypeError):
            layout = None
    bag._layout = layout
    return layout


def _fast_read(bag: Bag, topic: str, msgtype: str) -> RawMessages | None:
    """The fast path: this package's own storage readers (None: use ``rosbags`` instead).

    Raises:
        storage_mcap.McapFormatError: The MCAP records or indexes are damaged.
        sqlite3.Error: The sqlite3 file is damaged.
    """
    layout = _storage_layout(bag)
    if layout is None:
        return None
    storage, files, compression_mode = layout
    if compression_mode == "message" or storage not in ("mcap", "sqlite3") or not files:
        return None  # only rosbags decompresses each message; other plugins are its business
    try:
        if storage == "mcap":
            parts = [storage_mcap.read_topic(f, topic, msgtype) for f in files]
        else:
            parts = [storage_sqlite3.read_topic(f, topic, msgtype) for f in files]
    except storage_mcap.UnsupportedMcap:
        return None
    return merge(parts, msgtype)


@contextmanager
def open_bag(path: Path | str) -> Iterator[Bag]:
    """Open a rosbag2 directory (or a bare ``.mcap`` / ``.db3`` file) for reading.

    Raises:
        BagError: The path does not exist, is not a bag, or is truncated or corrupt (the
            message names the problem; callers add the path).
    """
    path = Path(path)
    if not path.exists():
        msg = "no such bag"
        raise BagError(msg)
    if path.is_dir() and not (path / "metadata.yaml").exists() and any(_storage_files(path)):
        yield _unclosed(path)
        return
    try:
        reader = Reader(path)
        reader.open()
    except Exception as err:  # rosbags raises several types for damaged files
        msg = f"cannot open bag ({_describe_open_error(err)})"
        raise BagError(msg) from err
    try:
        yield Bag(path, reader)
    finally:
        with suppress(Exception):
            reader.close()


def _storage_files(path: Path) -> Iterator[Path]:
    for suffix in STORAGE_SUFFIXES.values():
        yield from path.glob(f"*{suffix}")


def _unclosed(path: Path) -> Bag:
    """A bag directory without ``metadata.yaml``: what its storage files hold."""
    recovered = recover(path)
    total = sum(recovered.counts().values())
    warning = (
        f"the bag was not closed (no metadata.yaml; the recorder was killed?): read the {total} "
        f"complete messages on disk; 'mecanum_record --reindex {path}' repairs it"
    )
    return Bag(path, None, recovered, (warning,))


def _describe_open_error(err: Exception) -> str:
    # One line: a CLI prints this as its one error line (YAML errors span several lines).
    text = " ".join(str(err).split()) or type(err).__name__
    if "end magic" in text or "footer" in text.lower():
        return f"truncated or corrupt MCAP file: {text}"
    if isinstance(err, FileNotFoundError) or "metadata file" in text:
        return f"not a rosbag2 bag: {text}"
    return text


def list_topics(bag: Bag) -> dict[str, TopicInfo]:
    """Topics of an open bag, by name (a topic with several connections is summed)."""
    return bag.topics()


def read_raw(bag: Bag, topic: str) -> RawMessages:
    """Every serialized message of ``topic`` in ``bag``, in bag-timestamp order.

    Raises:
        BagError: The topic is not in the bag, or the bag's data is damaged.
    """
    return bag.read_raw(topic)
