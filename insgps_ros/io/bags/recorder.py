"""Recording ROS 2 bags: serialized messages in, a rosbag2 folder (MCAP or SQLite 3) out.

    with BagRecorder(Path("run.bag"), RecorderSettings(storage="mcap")) as rec:
        rec.write("/insgps/imu/raw", "insgps_msgs/msg/RawImuBlock", cdr_bytes, log_time_ns)

What a bag holds. A rosbag2 folder, format version 9 (what Jazzy's rosbag2 writes): storage files
``<name>_<k>.mcap`` (or ``.db3``) and ``metadata.yaml`` with topics, types, offered QoS, RIHS01
type hashes and per-file times. The files carry the full message definitions (MCAP schemas /
the ``message_definitions`` table), written by rosbags from the project's typestore, so ``ros2 bag``,
Foxglove and any MCAP reader decode them without the interface package installed. ``data`` is CDR
exactly as rclpy serializes it (``raw=True`` subscriptions), so recording copies bytes, never
re-encodes. ``log_time_ns`` is the receive time (ROS time: UTC ns, sim time under use_sim_time);
the navigation inside the messages uses their own stamps.

Rolling splits (long missions): a new file when the current one holds ``split_size_bytes`` of
messages or spans ``split_duration_s`` of log time. Each file is a complete MCAP / SQLite file on
its own; ``metadata.yaml`` is rewritten after every split and at close, listing the closed files.

Kill-safety. rosbags' writers keep the open MCAP chunk (up to 1 MiB, ~25 s of raw IMU) in memory
and commit SQLite only at close, so a killed recorder would lose that much or everything. Every
``flush_interval_s`` of log time the pending chunk is closed and flushed to the OS (SQLite:
committed), so a recorder killed by SIGKILL or a power cut of the process loses at most that much.
The file being written sits in ``<name>_<k>/`` until its split closes (rosbags names a storage file
after its folder); :mod:`.reader` reads such a bag up to its last complete message. This reaches
into two attributes of rosbags' storage writers (``close_chunk``/``bio`` of McapWriter, ``conn`` of
Sqlite3Writer; rosbags is pinned to 0.11 and a test fails if they change).

Errors. Opening a bag that exists, or in a missing or read-only folder, raises :class:`BagError`
naming the path (refuse to start). A message type the typestore does not know raises BagError
naming it at its first message. An I/O error while recording is logged once and counted in
:attr:`BagRecorder.stats` (the node keeps running); a write after close is counted and dropped.
"""

from __future__ import annotations

import logging
import os
import shutil
import threading
from collections import Counter
from dataclasses import dataclass
from io import StringIO
from pathlib import Path
from types import TracebackType
from typing import Any

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from ruamel.yaml import YAML

from insgps_ros.io.bags.errors import BagError
from insgps_ros.io.bags.typestore import typestore

log = logging.getLogger(__name__)

STORAGES = {"mcap": (StoragePlugin.MCAP, ".mcap"), "sqlite3": (StoragePlugin.SQLITE3, ".db3")}
METADATA = "metadata.yaml"
_RECORD_OVERHEAD_BYTES = 31        # MCAP message record header + index entry, per message


@dataclass(frozen=True)
class TopicQos:
    """The offered QoS written to metadata.yaml (what ``ros2 bag play`` re-offers)."""

    reliable: bool = True
    transient_local: bool = False
    depth: int = 10

    def rosbags(self) -> Qos:
        zero = QosTime(0, 0)
        return Qos(QosHistory.KEEP_LAST, self.depth,
                   QosReliability.RELIABLE if self.reliable else QosReliability.BEST_EFFORT,
                   QosDurability.TRANSIENT_LOCAL if self.transient_local else QosDurability.VOLATILE,
                   zero, zero, QosLiveliness.AUTOMATIC, zero, False)


@dataclass(frozen=True)
class RecorderSettings:
    """storage ``mcap`` (default) or ``sqlite3``; splits off when None; flush interval in log time."""

    storage: str = "mcap"
    split_size_bytes: int | None = None
    split_duration_s: float | None = None
    flush_interval_s: float = 1.0
    compress: bool = False           # MCAP: zstd-compressed chunks (rosbags' storage compression)

    def check(self) -> None:
        if self.storage not in STORAGES:
            raise BagError(f"bag storage {self.storage!r} not allowed; one of {sorted(STORAGES)}")
        if self.split_size_bytes is not None and self.split_size_bytes < 4096:
            raise BagError(f"split_size_bytes {self.split_size_bytes} not allowed; at least 4096")
        if self.split_duration_s is not None and not self.split_duration_s > 0:
            raise BagError(f"split_duration_s {self.split_duration_s} not allowed; > 0 s")
        if not self.flush_interval_s > 0:
            raise BagError(f"flush_interval_s {self.flush_interval_s} not allowed; > 0 s")
        if self.compress and self.storage != "mcap":
            raise BagError("compress is for mcap storage only")


class BagRecorder:
    """Writes serialized messages into a rosbag2 folder (module docstring). Thread-safe."""

    def __init__(self, path: Path, settings: RecorderSettings | None = None,
                 custom_data: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        self.settings = settings or RecorderSettings()
        self.settings.check()
        self.stats: Counter[str] = Counter()
        self._custom = dict(custom_data or {})
        self._lock = threading.Lock()
        self._qos: dict[str, TopicQos] = {}
        self._types: dict[str, str] = {}
        self._writer: Writer | None = None
        self._connections: dict[str, Any] = {}
        self._split = -1
        self._split_bytes = 0
        self._split_start_ns: int | None = None
        self._last_flush_ns: int | None = None
        self._closed_files: list[dict[str, Any]] = []   # metadata of each closed split
        self._closed = False
        self._failed = False
        parent = self.path.parent if str(self.path.parent) else Path(".")
        if self.path.exists():
            raise BagError(f"{self.path}: exists already; a bag is never overwritten")
        if not parent.is_dir():
            raise BagError(f"{self.path}: folder {parent} does not exist")
        if not os.access(parent, os.W_OK):
            raise BagError(f"{self.path}: folder {parent} is not writable")
        try:
            self.path.mkdir()
        except OSError as err:
            raise BagError(f"{self.path}: cannot create the bag folder: {err.strerror or err}") from err
        self._open_split()

    # -- public ------------------------------------------------------------------------------
    def declare(self, topic: str, msgtype: str, qos: TopicQos | None = None) -> None:
        """Name a topic's type and offered QoS before its first message (optional)."""
        with self._lock:
            known = self._types.get(topic)
            if known is not None and known != msgtype:
                raise BagError(f"{self.path}: topic {topic} declared as {known}, now {msgtype}")
            self._check_type(msgtype)
            self._types[topic] = msgtype
            if qos is not None:
                self._qos[topic] = qos

    def write(self, topic: str, msgtype: str, data: bytes | memoryview, log_time_ns: int) -> None:
        """Record one serialized message (CDR bytes as rclpy serializes them)."""
        with self._lock:
            if self._closed:
                self.stats["dropped_after_close"] += 1
                return
            known = self._types.get(topic)
            if known is None:
                self._check_type(msgtype)
                self._types[topic] = msgtype
            elif known != msgtype:
                raise BagError(f"{self.path}: topic {topic} has type {known}, a message came as {msgtype}")
            if self._failed:
                self.stats["dropped_after_error"] += 1
                return
            try:
                self._write(topic, msgtype, data, int(log_time_ns))
            except OSError as err:
                self._failed = True
                self.stats["write_errors"] += 1
                log.error("%s: recording stopped: %s", self.path, err.strerror or err)

    def close(self) -> None:
        """Finish the open split and write metadata.yaml (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._close_split()
                self._write_metadata()
            except OSError as err:
                self.stats["write_errors"] += 1
                raise BagError(f"{self.path}: cannot finish the bag: {err.strerror or err}") from err

    @property
    def files(self) -> list[Path]:
        return [self.path / name for f in self._closed_files for name in f["relative_file_paths"]]

    def __enter__(self) -> BagRecorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # -- inside ------------------------------------------------------------------------------
    def _check_type(self, msgtype: str) -> None:
        if msgtype not in typestore().fielddefs:
            raise BagError(f"{self.path}: message type {msgtype} is not known to the typestore "
                           "(ROS 2 Jazzy types and insgps_msgs)")

    def _split_name(self, k: int) -> str:
        return f"{self.path.name}_{k}"

    def _open_split(self) -> None:
        self._split += 1
        plugin, _ = STORAGES[self.settings.storage]
        writer = Writer(self.path / self._split_name(self._split), version=9, storage_plugin=plugin)
        if self.settings.compress:
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for key, value in self._custom.items():
            writer.set_custom_data(key, value)
        try:
            writer.open()
        except OSError as err:
            raise BagError(f"{self.path}: cannot open a storage file: {err.strerror or err}") from err
        self._writer = writer
        self._connections = {}
        self._split_bytes = 0
        self._split_start_ns = None

    def _write(self, topic: str, msgtype: str, data: bytes | memoryview, t_ns: int) -> None:
        s = self.settings
        if self._split_start_ns is not None and (
            (s.split_size_bytes is not None and self._split_bytes >= s.split_size_bytes)
            or (s.split_duration_s is not None and t_ns - self._split_start_ns >= s.split_duration_s * 1e9)
        ):
            self._close_split()
            self._write_metadata()
            self._open_split()
            self.stats["splits"] += 1
        assert self._writer is not None
        conn = self._connections.get(topic)
        if conn is None:
            qos = self._qos.get(topic, TopicQos())
            conn = self._writer.add_connection(topic, msgtype, typestore=typestore(),
                                               offered_qos_profiles=[qos.rosbags()])
            self._connections[topic] = conn
        self._writer.write(conn, t_ns, data)
        self._split_bytes += len(data) + _RECORD_OVERHEAD_BYTES
        self.stats["messages"] += 1
        self.stats["bytes"] += len(data)
        if self._split_start_ns is None:
            self._split_start_ns = t_ns
        if self._last_flush_ns is None:
            self._last_flush_ns = t_ns
        elif t_ns - self._last_flush_ns >= s.flush_interval_s * 1e9:
            self._flush()
            self._last_flush_ns = t_ns

    def _flush(self) -> None:
        """Make what was written so far survive a killed process (module docstring)."""
        assert self._writer is not None
        storage = self._writer.storage
        if isinstance(storage, McapWriter):
            if storage.chunk.bio.tell():
                storage.close_chunk()
            storage.bio.flush()
        elif isinstance(storage, Sqlite3Writer):
            storage.conn.commit()
        self.stats["flushes"] += 1

    def _close_split(self) -> None:
        writer, self._writer = self._writer, None
        if writer is None:
            return
        folder = writer.path
        empty = sum(writer.counts.values()) == 0
        writer.close()
        if empty:
            shutil.rmtree(folder)
            return
        meta = _load_yaml(folder / METADATA)["rosbag2_bagfile_information"]
        for name in meta["relative_file_paths"]:
            os.replace(folder / name, self.path / name)
        (folder / METADATA).unlink()
        folder.rmdir()
        self._closed_files.append(meta)

    def _write_metadata(self) -> None:
        if not self._closed_files:
            return
        text = _merged_metadata(self._closed_files, self.settings.storage)
        tmp = self.path / f".{METADATA}.partial"
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, self.path / METADATA)


def _load_yaml(path: Path) -> dict[str, Any]:
    data: dict[str, Any] = YAML(typ="safe").load(path.read_text(encoding="utf-8"))
    return data


def _merged_metadata(parts: list[dict[str, Any]], storage: str) -> str:
    """One metadata.yaml (rosbag2 version 9) for the files of several single-file metadata blocks."""
    files: list[dict[str, Any]] = []
    topics: dict[tuple[str, str], dict[str, Any]] = {}
    for part in parts:
        files.extend(part["files"])
        for t in part["topics_with_message_count"]:
            key = (t["topic_metadata"]["name"], t["topic_metadata"]["type"])
            if key in topics:
                topics[key]["message_count"] += t["message_count"]
            else:
                topics[key] = {"topic_metadata": dict(t["topic_metadata"]),
                               "message_count": t["message_count"]}
    start = min(f["starting_time"]["nanoseconds_since_epoch"] for f in files)
    end = max(f["starting_time"]["nanoseconds_since_epoch"] + f["duration"]["nanoseconds"] for f in files)
    first = parts[0]
    info = {
        "version": first["version"],
        "storage_identifier": storage,
        "relative_file_paths": [f["path"] for f in files],
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f["message_count"] for f in files),
        "topics_with_message_count": list(topics.values()),
        "compression_format": first["compression_format"],
        "compression_mode": first["compression_mode"],
        "files": files,
        "custom_data": first.get("custom_data"),
        "ros_distro": first.get("ros_distro", "rosbags"),
    }
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    out = StringIO()
    yaml.dump({"rosbag2_bagfile_information": info}, out)
    return out.getvalue()
