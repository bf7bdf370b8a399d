"""BagRecorder: rosbag2 folders that rosbags, rclpy and an independent MCAP reader (Foxglove's
``mcap`` + ``mcap-ros2-support``, decoding with the schemas stored in the file) all read; splits;
kill-safety (SIGKILL mid-recording); refusals."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import Reader
from ruamel.yaml import YAML

from insgps_ros.io.bags import BagError, BagRecorder, RecorderSettings, TopicQos
from insgps_ros.io.bags.reader import open_bag
from insgps_ros.nodes import msgcheck

T0_NS = 1_700_000_000_000_000_000


def _messages() -> list[tuple[str, str, Any]]:
    from sensor_msgs.msg import NavSatFix

    out: list[tuple[str, str, Any]] = []
    for name, msg in msgcheck.samples().items():
        out.append((f"/insgps/{name.lower()}", f"insgps_msgs/msg/{name}", msg))
    fix = NavSatFix()
    fix.header.frame_id = "gps"
    fix.latitude, fix.longitude, fix.altitude = 51.08, -114.13, 1100.5
    out.append(("/insgps/fix", "sensor_msgs/msg/NavSatFix", fix))
    return out


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_recorded_bag_reads_back_in_rosbags_and_rclpy(tmp_path: Path, storage: str) -> None:
    msgs = _messages()
    bag = tmp_path / "run"
    with BagRecorder(bag, RecorderSettings(storage=storage)) as rec:
        rec.declare("/insgps/fix", "sensor_msgs/msg/NavSatFix", TopicQos(reliable=False, depth=5))
        for k in range(3):
            for i, (topic, msgtype, msg) in enumerate(msgs):
                rec.write(topic, msgtype, serialize_message(msg), T0_NS + (k * 10 + i) * 1_000_000)
    assert rec.stats["messages"] == 3 * len(msgs)
    assert (bag / "metadata.yaml").exists()
    suffix = "mcap" if storage == "mcap" else "db3"
    assert sorted(p.name for p in bag.iterdir()) == sorted(["metadata.yaml", f"run_0.{suffix}"])
    by_type = {t: m for _, t, m in msgs}
    n = 0
    with Reader(bag) as reader:               # rosbags, through metadata.yaml
        assert {c.topic for c in reader.connections} == {t for t, _, _ in msgs}
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        assert qos["/insgps/fix"][0].depth == 5
        for conn, t_ns, raw in reader.messages():
            original = by_type[conn.msgtype]
            again = deserialize_message(bytes(raw), type(original))            # rclpy
            assert msgcheck.message_to_dict(again) == msgcheck.message_to_dict(original)
            assert t_ns >= T0_NS
            n += 1
    assert n == 3 * len(msgs)
    meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == storage
    assert all(t["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
               for t in meta["topics_with_message_count"])


def test_mcap_read_by_an_independent_reader_with_its_own_schemas(tmp_path: Path) -> None:
    """Foxglove's mcap reader and its ROS 2 decoder, using only the schemas inside the file."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    msgs = _messages()
    bag = tmp_path / "run"
    with BagRecorder(bag) as rec:
        for i, (topic, msgtype, msg) in enumerate(msgs):
            rec.write(topic, msgtype, serialize_message(msg), T0_NS + i)
    with open(bag / "run_0.mcap", "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == len(msgs)
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        decoded = {ch.topic: m for _, ch, _, m in reader.iter_decoded_messages()}
    for topic, _, msg in msgs:
        d = decoded[topic]
        for name, value in msgcheck.message_to_dict(msg).items():
            if isinstance(value, (int, float, str)) and not isinstance(value, bool):
                assert getattr(d, name) == pytest.approx(value), (topic, name)


def test_splits_by_duration_and_size(tmp_path: Path) -> None:
    from sensor_msgs.msg import TimeReference

    data = serialize_message(TimeReference(source="pps"))
    bag = tmp_path / "long"
    with BagRecorder(bag, RecorderSettings(split_duration_s=10.0)) as rec:
        for i in range(100):
            rec.write("/insgps/time/reference", "sensor_msgs/msg/TimeReference", data,
                      T0_NS + i * 500_000_000)
    assert [p.name for p in rec.files] == [f"long_{k}.mcap" for k in range(5)]
    with Reader(bag) as reader:
        assert reader.message_count == 100
        times = [t for _, t, _ in reader.messages()]
    assert times == sorted(times) and len(times) == 100
    bag2 = tmp_path / "big"
    with BagRecorder(bag2, RecorderSettings(storage="sqlite3", split_size_bytes=4096)) as rec:
        for i in range(400):
            rec.write("/x", "sensor_msgs/msg/TimeReference", data, T0_NS + i)
    assert len(rec.files) > 2 and all(f.suffix == ".db3" for f in rec.files)
    assert sum(1 for _ in open_bag(bag2).messages()) == 400


_KILLED = """
import sys, time
from pathlib import Path
from rclpy.serialization import serialize_message
from sensor_msgs.msg import TimeReference
from insgps_ros.io.bags import BagRecorder, RecorderSettings
rec = BagRecorder(Path(sys.argv[1]), RecorderSettings(storage=sys.argv[2], flush_interval_s=0.5))
data = serialize_message(TimeReference(source="pps"))
t0 = 1_700_000_000_000_000_000
for i in range(10**9):
    rec.write("/insgps/time/reference", "sensor_msgs/msg/TimeReference", data, t0 + i * 10_000_000)
    if i == 300:
        print("ready", flush=True)
    time.sleep(0.001)
"""


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_recorder_killed_leaves_a_bag_read_to_its_last_flush(tmp_path: Path, storage: str) -> None:
    bag = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-c", _KILLED, str(bag), storage], stdout=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
        time.sleep(0.3)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    assert not (bag / "metadata.yaml").exists()          # never closed
    journal = list(bag.rglob("*.db3-journal"))             # killed inside a transaction (most runs)
    b = open_bag(bag)
    times = [m.log_time_ns for m in b.messages()]
    # 300+ messages were written at 10 ms log-time steps, flushed every 0.5 s of log time
    assert len(times) >= 250, b.notes
    # Killed inside a commit (journal hot): rolled back before rosbags' immutable read (which ignored
    # it: "malformed"), the journal gone. Killed before the transaction touched the file (its
    # journal's header still zero, most kills): sqlite leaves it, nothing to roll back.
    rolled = any("rolled back to its last commit what was not committed" in n for n in b.notes)
    not_hot = any("left but not hot" in n for n in b.notes)
    left = list(bag.rglob("*.db3-journal"))
    assert (rolled, not_hot) == ((bool(journal and not left), bool(left)) if journal else (False, False)), \
        (journal, left, b.notes)
    assert times == [T0_NS + i * 10_000_000 for i in range(len(times))]   # a gap-free prefix
    if storage == "mcap":
        assert b.notes and "not closed by its writer" in b.notes[0]
    assert b.deserialize(next(iter(b.messages()))).source == "pps"


_HOT = """
import os, signal, sqlite3, sys
conn = sqlite3.connect(sys.argv[1])
if sys.argv[2] == "live":  # a recorder between two commits: a few rows in sqlite's cache, a journal
    conn.execute("INSERT INTO messages (topic_id, timestamp, data) SELECT topic_id, timestamp + 1, data "
                 "FROM messages LIMIT 50")
    print("open", flush=True)
    sys.stdin.readline()                                     # alive, inside its transaction
    sys.exit(0)
conn.execute("UPDATE messages SET data = randomblob(300)")   # every page of the table changed, not committed
conn.execute("INSERT INTO messages (topic_id, timestamp, data) "
             "SELECT topic_id, timestamp + 1, randomblob(300) FROM messages")
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_hot_journal_is_rolled_back_to_the_last_commit(tmp_path: Path) -> None:
    """A writer killed inside a transaction that had changed committed pages (deterministic, unlike
    the kill above): rosbags' immutable open reads a half-written file ("malformed"); open_bag rolls
    the journal back with one cheap sqlite read (reader._roll_back_hot_journal) and reads exactly
    the committed messages. A live writer's journal is not hot: nothing rolled back, nothing noted."""
    from sensor_msgs.msg import TimeReference

    bag = tmp_path / "hot"
    data = serialize_message(TimeReference(source="pps"))
    with BagRecorder(bag, RecorderSettings(storage="sqlite3")) as rec:
        for i in range(3000):
            rec.write("/insgps/time/reference", "sensor_msgs/msg/TimeReference", data, T0_NS + i * 10_000_000)
    db = next(bag.glob("*.db3"))
    committed = [T0_NS + i * 10_000_000 for i in range(3000)]
    live = subprocess.Popen([sys.executable, "-c", _HOT, str(db), "live"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert live.stdout is not None and live.stdout.readline().strip() == "open"
        b = open_bag(bag)
        assert [m.log_time_ns for m in b.messages()] == committed
        assert not any("rolled back" in n for n in b.notes), b.notes
        assert any("hot_0.db3-journal left but not hot" in n for n in b.notes), b.notes
        assert Path(f"{db}-journal").exists()                 # the live writer's, left alone
    finally:
        live.communicate("\n", timeout=30)                   # it ends without committing
    subprocess.run([sys.executable, "-c", _HOT, str(db), "kill"], check=False)
    assert Path(f"{db}-journal").exists()
    with pytest.raises(Exception, match="malformed"), Reader(db) as reader:   # rosbags alone
        sum(1 for _ in reader.messages())
    b = open_bag(bag)
    assert [m.log_time_ns for m in b.messages()] == committed
    assert b.deserialize(next(iter(b.messages()))).source == "pps"
    assert any(f"{db}: not closed by its writer (hot_0.db3-journal left)" in n
               and "rolled back to its last commit" in n for n in b.notes), b.notes
    assert not Path(f"{db}-journal").exists()


def test_refusals(tmp_path: Path) -> None:
    (tmp_path / "exists").mkdir()
    with pytest.raises(BagError, match="exists already"):
        BagRecorder(tmp_path / "exists")
    with pytest.raises(BagError, match="does not exist"):
        BagRecorder(tmp_path / "no" / "bag")
    with pytest.raises(BagError, match="storage 'rosbag1' not allowed"):
        BagRecorder(tmp_path / "b", RecorderSettings(storage="rosbag1"))
    rec = BagRecorder(tmp_path / "c")
    with pytest.raises(BagError, match="pkg/msg/Nope is not known"):
        rec.write("/x", "pkg/msg/Nope", b"\x00\x01\x00\x00", T0_NS)
    rec.close()
    rec.write("/x", "sensor_msgs/msg/TimeReference", b"", T0_NS)      # after close: counted, no raise
    assert rec.stats["dropped_after_close"] == 1
    assert not any((tmp_path / "c").iterdir())          # nothing written: no file looks like a bag
