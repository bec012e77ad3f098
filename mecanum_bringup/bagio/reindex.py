"""Bags left unclosed by a killed recorder: read what is on disk, and repair them.

:func:`recover` reads every complete message of a bag directory without ``metadata.yaml`` (MCAP:
record by record up to the first cut or damaged byte; sqlite3: the committed rows, the WAL
included). :func:`reindex` (``mecanum_record --reindex BAG``, the counterpart of
``ros2 bag reindex``) then rewrites an unclosed MCAP file with its summary and footer and writes
``metadata.yaml``, so that rosbags, the ``mcap`` library and ``ros2 bag info`` open the bag.
"""

from __future__ import annotations

import sqlite3
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from mecanum_bringup.bagio import storage_mcap
from mecanum_bringup.bagio.messages import RawMessages
from mecanum_bringup.bagio.metadata import BagMetadata, TopicRecord, parse_qos_profiles
from mecanum_bringup.bagio.writer_mcap import McapWriter, TopicSpec
from mecanum_bringup.errors import BagError

STORAGE_SUFFIXES = {"mcap": ".mcap", "sqlite3": ".db3"}


@dataclass
class RecoveredFile:
    """What one storage file of an unclosed bag holds.

    Attributes:
        path: The file.
        closed: The file was finished (MCAP footer present / no WAL left to fold).
        topics: Topic specs by name.
        messages: Per topic: (log time ns, publish time ns, bytes) in file order.
    """

    path: Path
    closed: bool
    topics: dict[str, TopicSpec] = field(default_factory=dict)
    messages: dict[str, list[tuple[int, int, bytes]]] = field(default_factory=dict)

    def count(self, topic: str) -> int:
        """Messages of ``topic`` recovered."""
        return len(self.messages.get(topic, ()))


@dataclass
class Recovered:
    """Everything recoverable of an unclosed bag.

    Attributes:
        bag: The bag directory.
        storage: ``mcap`` or ``sqlite3``.
        files: One entry per storage file, in name order.
    """

    bag: Path
    storage: str
    files: list[RecoveredFile]

    def counts(self) -> dict[str, int]:
        """Messages recovered per topic."""
        out: dict[str, int] = defaultdict(int)
        for f in self.files:
            for topic in f.topics:
                out[topic] += f.count(topic)
        return dict(out)

    def topic_spec(self, topic: str) -> TopicSpec:
        """The spec of ``topic`` (from the first file that has it)."""
        return next(f.topics[topic] for f in self.files if topic in f.topics)

    def raw(self, topic: str) -> RawMessages:
        """Every recovered message of ``topic``, in bag-timestamp order."""
        rows = sorted(
            (m for f in self.files for m in f.messages.get(topic, ())), key=lambda m: m[0]
        )
        source = "mcap-scan" if self.storage == "mcap" else "sqlite3"
        return RawMessages.from_list(
            self.topic_spec(topic).msgtype,
            [m[2] for m in rows],
            [m[0] for m in rows],
            source=source,
        )

    def metadata(self) -> BagMetadata:
        """The ``metadata.yaml`` the bag should have."""
        times = [m[0] for f in self.files for ms in f.messages.values() for m in ms]
        start = min(times) if times else 0
        topics = tuple(
            TopicRecord(
                name,
                self.topic_spec(name).msgtype,
                count,
                self.topic_spec(name).offered_qos_profiles,
                self.topic_spec(name).type_hash,
            )
            for name, count in self.counts().items()
        )
        file_times = [[m[0] for ms in f.messages.values() for m in ms] for f in self.files]
        return BagMetadata(
            storage_identifier=self.storage,
            relative_file_paths=tuple(f.path.name for f in self.files),
            starting_time_ns=start,
            duration_ns=(max(times) - start) if times else 0,
            topics=topics,
            file_message_counts=tuple(len(t) for t in file_times),
            file_starting_times_ns=tuple(min(t) if t else 0 for t in file_times),
            file_durations_ns=tuple(max(t) - min(t) if t else 0 for t in file_times),
        )


def storage_files(bag: Path) -> tuple[str, list[Path]]:
    """The storage plugin and files of a bag directory, from the files' suffixes.

    Raises:
        BagError: No ``.mcap`` or ``.db3`` file, or both kinds.
    """
    found = {
        storage: sorted(bag.glob(f"*{suffix}")) for storage, suffix in STORAGE_SUFFIXES.items()
    }
    kinds = [s for s, files in found.items() if files]
    if len(kinds) != 1:
        what = "no .mcap or .db3 file" if not kinds else "both .mcap and .db3 files"
        msg = f"{what} in {bag}"
        raise BagError(msg)
    return kinds[0], found[kinds[0]]


def recover(bag: Path) -> Recovered:
    """Read every complete message of a bag directory (closed or not).

    Raises:
        BagError: No storage file, or a file that is not MCAP / a rosbag2 sqlite3 database.
    """
    storage, files = storage_files(bag)
    read = _recover_mcap if storage == "mcap" else _recover_sqlite3
    return Recovered(bag, storage, [read(f) for f in files])


def _recover_mcap(path: Path) -> RecoveredFile:
    try:
        scan = storage_mcap.scan(path)
    except (storage_mcap.McapFormatError, OSError) as err:
        msg = f"{path.name}: {err}"
        raise BagError(msg) from err
    summary = scan.summary
    out = RecoveredFile(path, scan.closed)
    by_channel: dict[int, str] = {}
    for cid, channel in summary.channels.items():
        schema = summary.schemas.get(channel.schema_id)
        if schema is None:
            continue  # messages without a type cannot be decoded
        try:
            qos = parse_qos_profiles(channel.metadata.get("offered_qos_profiles", ""))
        except ValueError:
            qos = ()
        out.topics.setdefault(
            channel.topic,
            TopicSpec(
                channel.topic,
                schema.name,
                schema.data.decode("utf-8", "replace"),
                channel.metadata.get("topic_type_hash", ""),
                qos,
                schema.encoding,
            ),
        )
        out.messages.setdefault(channel.topic, [])
        by_channel[cid] = channel.topic
    for m in scan.messages:
        topic = by_channel.get(m.channel_id)
        if topic is not None:
            out.messages[topic].append((m.log_time_ns, m.publish_time_ns, m.data))
    return out


def _recover_sqlite3(path: Path) -> RecoveredFile:
    wal = path.with_name(path.name + "-wal")
    closed = not wal.exists()
    try:
        # Read-write so that sqlite folds a WAL or rolls back a hot journal left by a kill.
        db = sqlite3.connect(str(path))
        try:
            definitions = {
                t: (e, d)
                for t, e, d in db.execute(
                    "SELECT topic_type, encoding, encoded_message_definition"
                    " FROM message_definitions"
                )
            }
            topics = db.execute(
                "SELECT id, name, type, offered_qos_profiles, type_description_hash FROM topics"
                " ORDER BY id"
            ).fetchall()
            rows = db.execute(
                "SELECT topic_id, timestamp, data FROM messages ORDER BY id"
            ).fetchall()
        finally:
            db.close()
    except sqlite3.Error as err:
        msg = f"{path.name}: not a readable rosbag2 sqlite3 file ({err})"
        raise BagError(msg) from err
    out = RecoveredFile(path, closed)
    names: dict[int, str] = {}
    for tid, name, msgtype, qos_text, type_hash in topics:
        try:
            qos = parse_qos_profiles(qos_text or "")
        except ValueError:
            qos = ()
        encoding, definition = definitions.get(msgtype, ("ros2msg", ""))
        out.topics.setdefault(name, TopicSpec(name, msgtype, definition, type_hash, qos, encoding))
        out.messages.setdefault(name, [])
        names[tid] = name
    for tid, timestamp, data in rows:
        name = names.get(tid)
        if name is not None:
            out.messages[name].append((int(timestamp), int(timestamp), bytes(data)))
    return out


@dataclass(frozen=True)
class ReindexReport:
    """What :func:`reindex` recovered.

    Attributes:
        bag: The bag directory.
        storage: ``mcap`` or ``sqlite3``.
        counts: Messages recovered per topic.
        rewritten: Storage files rewritten (an MCAP file without its summary and footer).
        metadata: The ``metadata.yaml`` written.
    """

    bag: Path
    storage: str
    counts: dict[str, int]
    rewritten: tuple[Path, ...]
    metadata: Path


def reindex(bag: Path | str) -> ReindexReport:
    """Rebuild ``metadata.yaml`` (and an unclosed MCAP file's summary and footer) from disk.

    Raises:
        BagError: No bag there, or nothing recoverable (no message on disk).
    """
    bag = Path(bag)
    if not bag.is_dir():
        msg = f"{bag}: not a bag directory"
        raise BagError(msg)
    recovered = recover(bag)
    counts = recovered.counts()
    if sum(counts.values()) == 0:
        msg = f"{bag}: nothing recoverable (no complete message on disk)"
        raise BagError(msg)
    rewritten: list[Path] = []
    metadata = recovered.metadata()
    for f in recovered.files:
        if recovered.storage == "mcap" and not f.closed:
            _rewrite_mcap(f, metadata)
            rewritten.append(f.path)
        elif recovered.storage == "sqlite3":
            _finish_sqlite3(f.path, metadata)
    return ReindexReport(bag, recovered.storage, counts, tuple(rewritten), metadata.write(bag))


def _rewrite_mcap(recovered: RecoveredFile, metadata: BagMetadata) -> None:
    """Write the recovered messages into a complete MCAP file that replaces the original."""
    tmp = recovered.path.with_name(recovered.path.name + ".reindex")
    tmp.unlink(missing_ok=True)
    writer = McapWriter(tmp, fsync=False)
    try:
        ids = {name: writer.add_channel(spec) for name, spec in recovered.topics.items()}
        merged = sorted(
            (m[0], i, name, m) for name, ms in recovered.messages.items() for i, m in enumerate(ms)
        )
        for _, _, name, (log_ns, pub_ns, data) in merged:
            writer.write(ids[name], log_ns, data, pub_ns)
        writer.close(metadata)
    except BaseException:
        writer.abort()
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(recovered.path)


def _finish_sqlite3(path: Path, metadata: BagMetadata) -> None:
    """Fold the WAL into the file and store the bag metadata, as a clean close would."""
    try:
        db = sqlite3.connect(str(path))
        try:
            db.execute("DELETE FROM metadata")
            db.execute(
                "INSERT INTO metadata (metadata_version, metadata) VALUES (?, ?)",
                (9, metadata.serialized()),
            )
            db.commit()
            db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
            db.execute("PRAGMA journal_mode=DELETE")
        finally:
            db.close()
    except sqlite3.Error as err:
        msg = f"{path.name}: cannot finish the sqlite3 file ({err})"
        raise BagError(msg) from err
