"""Reading ROS 2 bags robustly: whole, split, cut short, or from another version of the messages.

    bag = open_bag(Path("run.bag"))          # a rosbag2 folder, or one .mcap / .db3 file
    bag.topics                               # {topic: msgtype}
    bag.check_types(["/insgps/imu/raw"])     # BagError naming the type if the bag's definition differs
    for m in bag.messages({"/insgps/imu/raw"}):
        msg = bag.deserialize(m)             # rosbags dataclass (same field names as rclpy's)

Where the files come from. ``metadata.yaml`` lists the closed files; storage files it does not
list (the split a killed recorder was writing, in ``<name>_<k>/``, or a bag whose metadata was
never written) are read too, in split order. Each file is read with rosbags; an MCAP file without
its summary and footer (the writer did not close it) is read by a linear scan of its records with
the ``mcap`` package (Foxglove's reference reader) up to the last complete record, and the bag's
:attr:`Bag.notes` say so, with the time of the last message read. A SQLite file is read up to its
last commit: a hot rollback journal (or WAL) that a killed writer left is rolled back first with
an ordinary sqlite open (rosbags opens the file immutable, which ignores it).

Message versions. The bag stores each type's definition (MCAP schema / SQLite
``message_definitions``). :meth:`Bag.check_types` rebuilds the type from the bag's definition and
compares its RIHS01 hash (the ROS 2 type-description hash, independent of comments and layout)
with this version's typestore; a difference is a BagError naming the type, the topic and the fields
that differ, instead of bytes decoded into wrong numbers.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import Reader
from rosbags.rosbag2.errors import ReaderError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from ruamel.yaml import YAML

from insgps_ros.io.bags.errors import BagError
from insgps_ros.io.bags.typestore import typestore

log = logging.getLogger(__name__)
_SPLIT = re.compile(r"_(\d+)\.(?:mcap|db3)$")
_STORAGE_SUFFIXES = (".mcap", ".db3")


@dataclass(frozen=True)
class BagMessage:
    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes | memoryview


@dataclass
class _Topic:
    msgtype: str
    msgdef: str          # the bag's definition text (ros2msg), "" when the bag has none
    count: int = 0


@dataclass
class Bag:
    """A bag's storage files, topics and definitions (see :func:`open_bag`)."""

    path: Path
    files: list[Path]
    topics_info: dict[str, _Topic] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    cut_short: list[Path] = field(default_factory=list)

    @property
    def topics(self) -> dict[str, str]:
        return {t: i.msgtype for t, i in self.topics_info.items()}

    def count(self, topic: str) -> int:
        info = self.topics_info.get(topic)
        return 0 if info is None else info.count

    def check_types(self, topics: Collection[str]) -> None:
        """BagError when a topic's type in the bag is not this version's (module docstring)."""
        here = typestore()
        for topic in topics:
            info = self.topics_info.get(topic)
            if info is None or not info.msgdef:
                continue
            msgtype = info.msgtype
            if msgtype not in here.fielddefs:
                raise BagError(f"{self.path}: topic {topic} has type {msgtype}, unknown to this version")
            try:
                theirs = get_typestore(Stores.EMPTY)
                theirs.register(get_types_from_msg(info.msgdef, msgtype))
                their_hash = theirs.hash_rihs01(msgtype)
            except Exception as err:  # a definition rosbags cannot parse is itself a mismatch
                raise BagError(f"{self.path}: topic {topic}: the bag's definition of {msgtype} does not "
                               f"parse: {err}") from err
            if their_hash != here.hash_rihs01(msgtype):
                raise BagError(f"{self.path}: topic {topic}: {msgtype} in the bag is another version of "
                               f"the message ({_field_difference(theirs, here, msgtype)}); replay it with "
                               "the insgps_ros version that recorded it")

    def messages(self, topics: Collection[str] | None = None) -> Iterator[BagMessage]:
        """Messages of ``topics`` (all when None), file by file in split order, each file in log time."""
        want = None if topics is None else set(topics)
        for path in self.files:
            yield from _file_messages(path, want, self)

    def deserialize(self, message: BagMessage) -> Any:
        store = typestore()
        try:
            return store.deserialize_cdr(message.data, message.msgtype)
        except Exception as err:
            padded = _deserialize_padded(store, message)
            if padded is not None:
                return padded
            raise BagError(f"{self.path}: a {message.msgtype} message on {message.topic} at log time "
                           f"{message.log_time_ns} ns does not decode: {err}") from err


def _deserialize_padded(store: Any, message: BagMessage) -> Any:
    """rclpy (Fast-CDR) aligns an empty trailing sequence of 8-byte elements (a RawImuBlock
    without per-sample times) and leaves 4 bytes of uninitialized padding after it; rosbags 0.11
    tolerates at most 3 trailing bytes and refuses the message. Accept it when what is left after
    the decoded message is less than one 8-byte alignment (CDR padding carries no data)."""
    raw = bytes(message.data)
    if len(raw) < 4 or raw[:2] not in (b"\x00\x00", b"\x00\x01"):
        return None
    msgdef = store.get_msgdef(message.msgtype)
    func = msgdef.deserialize_cdr_le if raw[1] else msgdef.deserialize_cdr_be
    try:
        msg, pos = func(raw[4:], 0, msgdef.cls, store)
    except Exception:
        return None
    rest = raw[4 + pos:]
    return msg if len(rest) < 8 else None


def _field_difference(theirs: Any, here: Any, msgtype: str) -> str:
    def fields(store: Any) -> dict[str, str]:
        _, defs = store.fielddefs[msgtype]
        return {name: repr(desc) for name, desc in defs}

    try:
        a, b = fields(theirs), fields(here)
    except KeyError:
        return "its definition differs"
    only_bag = sorted(set(a) - set(b))
    only_here = sorted(set(b) - set(a))
    changed = sorted(k for k in set(a) & set(b) if a[k] != b[k])
    parts = []
    if only_bag:
        parts.append(f"fields only in the bag: {', '.join(only_bag)}")
    if only_here:
        parts.append(f"fields only in this version: {', '.join(only_here)}")
    if changed:
        parts.append(f"fields of another type: {', '.join(changed)}")
    return "; ".join(parts) or "a nested type differs"


def _split_key(path: Path) -> tuple[int, str]:
    m = _SPLIT.search(path.name)
    return (int(m.group(1)) if m else -1, path.name)


def _storage_files(path: Path) -> list[Path]:
    listed: list[Path] = []
    meta = path / "metadata.yaml"
    if meta.exists():
        try:
            data = YAML(typ="safe").load(meta.read_text(encoding="utf-8"))
            names = data["rosbag2_bagfile_information"]["relative_file_paths"]
            listed = [path / n for n in names if (path / n).exists()]
        except Exception as err:
            log.warning("%s: unreadable (%s); reading the storage files themselves", meta, err)
    found = [p for p in path.iterdir() if p.suffix in _STORAGE_SUFFIXES and p.is_file()]
    for sub in path.iterdir():          # a split still open when the recorder stopped
        if sub.is_dir():
            found += [p for p in sub.iterdir() if p.suffix in _STORAGE_SUFFIXES and p.is_file()]
    files = {p.resolve(): p for p in [*listed, *found]}
    return sorted(files.values(), key=_split_key)


def open_bag(path: Path) -> Bag:
    """Index a bag: its files, topics with types, definitions and counts (one pass over each file's
    summary; a file cut short is scanned). BagError naming the path when there is nothing to read."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag (folder or .mcap / .db3 file)")
    if path.is_dir():
        files = _storage_files(path)
        if not files:
            raise BagError(f"{path}: no .mcap or .db3 storage file in the folder: not a ROS 2 bag")
    elif path.suffix in _STORAGE_SUFFIXES:
        files = [path]
    else:
        raise BagError(f"{path}: not a ROS 2 bag (a folder, or a .mcap / .db3 file)")
    bag = Bag(path, files)
    for f in files:
        _index_file(f, bag)
    if not bag.topics_info:
        why = f" ({bag.notes[0]})" if bag.notes else ""
        raise BagError(f"{path}: the bag holds no topics{why}")
    return bag


def _add_topic(bag: Bag, topic: str, msgtype: str, msgdef: str, count: int, source: Path) -> None:
    info = bag.topics_info.get(topic)
    if info is None:
        bag.topics_info[topic] = _Topic(msgtype, msgdef, count)
    elif info.msgtype != msgtype:
        raise BagError(f"{source}: topic {topic} has type {msgtype}, other files of the bag {info.msgtype}")
    else:
        info.count += count
        info.msgdef = info.msgdef or msgdef


_SQLITE_LOCK_WAIT_S = 0.5  # a live writer's transaction: do not wait for it


def _roll_back_hot_journal(path: Path, bag: Bag) -> bool:
    """A SQLite file whose writer was killed inside a transaction keeps a hot rollback journal
    (``<file>-journal``) or an unmerged ``-wal``; rosbags opens the file ``immutable``, which ignores
    them and can read a half-written page ("database disk image is malformed"). An ordinary sqlite
    open rolls the journal back (replays the WAL) to the last commit, as any ROS 2 tool's open would;
    it changes the file in place (a writer still running holds its lock: sqlite leaves its journal
    alone), and the bag's notes say so. True when it was rolled back.

    The first read lock does it (sqlite rolls a hot journal back before it reads; the last
    connection's close checkpoints a WAL), so one read of the schema's first page suffices: no
    whole-file check here; a page damaged otherwise is rosbags' open's "cannot read" (it counts the
    messages of every topic)."""
    import sqlite3

    leftovers = [q for q in (Path(f"{path}-journal"), Path(f"{path}-wal")) if q.exists()]
    if not leftovers:
        return False
    try:
        conn = sqlite3.connect(path, timeout=_SQLITE_LOCK_WAIT_S)
        try:
            conn.execute("SELECT count(*) FROM sqlite_master").fetchone()
        finally:
            conn.close()
    except sqlite3.OperationalError as err:
        if "locked" not in str(err):
            raise BagError(f"{path}: cannot roll back its journal {leftovers[0].name}: {err}") from err
        return False  # its writer is alive: the journal is not hot; rosbags reads the last commit
    except sqlite3.Error as err:
        raise BagError(f"{path}: cannot roll back its journal {leftovers[0].name}: {err}") from err
    left = [q for q in leftovers if q.exists()]
    if left:  # sqlite found it not hot: its magic not yet written, so the file holds the last commit
        bag.notes.append(f"{path}: {left[0].name} left but not hot (its writer is alive, or was killed "
                         "before it changed the file): read to its last commit")
        return False
    bag.notes.append(f"{path}: not closed by its writer ({leftovers[0].name} left); opened with sqlite "
                     "first, which rolled back to its last commit what was not committed")
    return True


def _index_file(path: Path, bag: Bag) -> None:
    if path.suffix != ".mcap":
        _roll_back_hot_journal(path, bag)  # before rosbags' immutable read, which would ignore it
    try:
        with Reader(path) as reader:
            counts: dict[str, int] = {}
            for c in reader.connections:
                counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
            for c in reader.connections:
                msgdef = c.msgdef.data if c.msgdef is not None else ""
                _add_topic(bag, c.topic, c.msgtype, msgdef, counts.pop(c.topic, 0), path)
            return
    except ReaderError as err:
        if path.suffix != ".mcap":
            raise BagError(f"{path}: cannot read: {err}") from err
        reason = str(err)
    # an MCAP file that was not closed: scan its records
    topics: dict[str, tuple[str, str]] = {}
    counts = {}
    last = None
    for topic, msgtype, msgdef, t_ns, _ in _scan_mcap(path, bag, None):
        topics.setdefault(topic, (msgtype, msgdef))
        counts[topic] = counts.get(topic, 0) + 1
        last = t_ns
    for topic, (msgtype, msgdef) in topics.items():
        _add_topic(bag, topic, msgtype, msgdef, counts[topic], path)
    bag.cut_short.append(path)
    bag.notes.append(f"{path}: not closed by its writer ({reason}); read up to its last complete "
                     f"message ({sum(counts.values())} messages, last log time {last} ns)")


def _file_messages(path: Path, want: set[str] | None, bag: Bag) -> Iterator[BagMessage]:
    if path in bag.cut_short:
        for topic, msgtype, _, t_ns, data in _scan_mcap(path, bag, want):
            yield BagMessage(topic, msgtype, t_ns, data)
        return
    try:
        with Reader(path) as reader:
            conns = [c for c in reader.connections if want is None or c.topic in want]
            if not conns:
                return
            for conn, t_ns, data in reader.messages(connections=conns):
                yield BagMessage(conn.topic, conn.msgtype, int(t_ns), data)
    except ReaderError as err:
        raise BagError(f"{path}: cannot read: {err}") from err
    except Exception as err:  # the storage's own errors (sqlite's CorruptError on a page being written)
        raise BagError(f"{path}: cannot read: {type(err).__name__}: {err}") from err


def _scan_mcap(path: Path, bag: Bag, want: set[str] | None
               ) -> Iterator[tuple[str, str, str, int, bytes]]:
    """(topic, msgtype, definition, log time, data) of every complete message record, in file order."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, tuple[str, str]] = {}
    channels: dict[int, tuple[str, int]] = {}
    with open(path, "rb") as fh:
        records = StreamReader(fh, record_size_limit=1 << 32).records
        while True:
            try:
                rec = next(records)
            except StopIteration:
                return
            except (McapError, ValueError, EOFError, OSError) as err:     # cut short: stop there
                log.debug("%s: scan stopped: %s", path, err)
                return
            except Exception as err:   # struct.error, zstd/lz4 errors on a torn chunk
                log.debug("%s: scan stopped: %r", path, err)
                return
            if isinstance(rec, Schema):
                schemas[rec.id] = (rec.name, rec.data.decode("utf-8", "replace"))
            elif isinstance(rec, Channel):
                channels[rec.id] = (rec.topic, rec.schema_id)
            elif isinstance(rec, Message):
                ch = channels.get(rec.channel_id)
                if ch is None:
                    continue
                topic, sid = ch
                if want is not None and topic not in want:
                    continue
                name, text = schemas.get(sid, ("", ""))
                yield topic, name, text, int(rec.log_time), rec.data
