"""open_bag: a bag cut at any byte reads as a gap-free prefix of the whole; an unclosed split next to
closed ones; another version of a message is refused naming the type; not-a-bag refusals."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import StoragePlugin, Writer

from insgps_ros.io.bags import BagError, BagRecorder, RecorderSettings
from insgps_ros.io.bags.reader import open_bag
from insgps_ros.io.bags.typestore import typestore
from insgps_ros.nodes import msgcheck

T0_NS = 1_700_000_000_000_000_000
RAW = "insgps_msgs/msg/RawImuBlock"


def _record(bag: Path, n: int, settings: RecorderSettings | None = None) -> None:
    raw = msgcheck.samples()["RawImuBlock"]
    with BagRecorder(bag, settings or RecorderSettings(flush_interval_s=0.05)) as rec:
        for i in range(n):
            raw.sequence = i
            rec.write("/insgps/imu/raw", RAW, serialize_message(raw), T0_NS + i * 100_000_000)


def test_mcap_cut_at_any_byte_reads_a_prefix(tmp_path: Path) -> None:
    whole = tmp_path / "whole"
    _record(whole, 200)
    full = [(m.log_time_ns, bytes(m.data)) for m in open_bag(whole).messages()]
    assert len(full) == 200
    data = (whole / "whole_0.mcap").read_bytes()
    for cut in (len(data) - 1, len(data) * 3 // 4, len(data) // 2, len(data) // 7, 200):
        bag = tmp_path / f"cut{cut}"
        bag.mkdir()
        (bag / "cut_0.mcap").write_bytes(data[:cut])       # no metadata.yaml, no footer
        if cut == 200:                                     # not even one complete chunk
            with pytest.raises(BagError, match=r"holds no topics.*not closed by its writer"):
                open_bag(bag)
            continue
        b = open_bag(bag)
        got = [(m.log_time_ns, bytes(m.data)) for m in b.messages()]
        assert got == full[: len(got)], cut
        assert b.count("/insgps/imu/raw") == len(got)
        assert "not closed by its writer" in b.notes[0]
        if cut > len(data) // 2:
            assert len(got) > 90        # flushed every 0.05 s of log time: little is lost


def test_closed_splits_and_an_unclosed_one(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    _record(bag, 100, RecorderSettings(split_duration_s=6.0, flush_interval_s=0.05))
    files = sorted(p.name for p in bag.glob("*.mcap"))
    assert len(files) == 2          # 60 + 40 messages
    # as a killed recorder leaves it: the last split still in its folder, unlisted, without footer
    last = bag / files[-1]
    data = last.read_bytes()
    folder = bag / last.stem
    folder.mkdir()
    (folder / last.name).write_bytes(data[: len(data) // 2])
    last.unlink()
    b = open_bag(bag)
    seqs = [b.deserialize(m).sequence for m in b.messages()]
    assert seqs == list(range(len(seqs))) and 60 < len(seqs) < 100
    assert len(b.notes) == 1 and last.name in b.notes[0]


def test_another_version_of_a_message_is_refused_naming_the_type(tmp_path: Path) -> None:
    store = typestore()
    msgdef, _ = store.generate_msgdef(RAW, ros_version=2)
    old = msgdef.replace("float64 time_sigma_ns\n", "")
    assert old != msgdef
    bag = tmp_path / "old"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/insgps/imu/raw", RAW, msgdef=old, rihs01="RIHS01_" + "0" * 64)
        w.write(conn, T0_NS, b"\x00\x01\x00\x00" + bytes(64))
        good = w.add_connection("/insgps/fix", "sensor_msgs/msg/NavSatFix", typestore=store)
        w.write(good, T0_NS, serialize_message(_fix()))
    b = open_bag(bag)
    b.check_types(["/insgps/fix", "/not/there"])              # fine: same definition; absent topic
    with pytest.raises(BagError, match=r"/insgps/imu/raw: insgps_msgs/msg/RawImuBlock in the bag is "
                                       r"another version.*fields only in this version: time_sigma_ns"):
        b.check_types(["/insgps/imu/raw"])


def _fix() -> object:
    from sensor_msgs.msg import NavSatFix

    return NavSatFix()


def test_not_a_bag(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="no such bag"):
        open_bag(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match=r"no \.mcap or \.db3"):
        open_bag(tmp_path / "empty")
    (tmp_path / "x.csv").write_text("a,b\n")
    with pytest.raises(BagError, match="not a ROS 2 bag"):
        open_bag(tmp_path / "x.csv")
    bag = tmp_path / "garbage"
    bag.mkdir()
    (bag / "garbage_0.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="holds no topics"):
        open_bag(bag)


def test_single_storage_file_is_a_bag(tmp_path: Path) -> None:
    _record(tmp_path / "b", 10)
    one = tmp_path / "one.mcap"
    shutil.copy(tmp_path / "b" / "b_0.mcap", one)
    assert sum(1 for _ in open_bag(one).messages()) == 10


def test_a_storage_error_while_reading_is_a_bag_error_naming_the_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A storage library's own exception in the middle of a file (sqlite's CorruptError when a page
    is being written, seen reading a bag whose writer was busy) reaches the caller as BagError with
    the file, not as the library's type: the launcher's report and the CLIs catch DataError."""
    from insgps_ros.io.bags import reader as bag_reader
    from insgps_ros.nodes.bag_reader import read_run

    bag = tmp_path / "bag"
    _record(bag, 20, RecorderSettings(storage="sqlite3"))
    real = bag_reader.Reader

    class Torn(real):  # type: ignore[misc, valid-type]
        def messages(self, *args: object, **kwargs: object):  # type: ignore[no-untyped-def]
            for i, item in enumerate(super().messages(*args, **kwargs)):
                if i == 5:
                    raise RuntimeError("database disk image is malformed")
                yield item

    assert len(list(open_bag(bag).messages())) == 20
    monkeypatch.setattr(bag_reader, "Reader", Torn)
    with pytest.raises(BagError, match=r"bag_0\.db3: cannot read: RuntimeError: database disk image is"):
        list(open_bag(bag).messages())
    with pytest.raises(BagError, match="malformed"):
        read_run(bag)
