"""Byte sources: a pty opened as a serial port (pyserial), a TCP receiver port, files; config checks."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from insgps_ros.cli import main
from insgps_ros.io.errors import DataError
from insgps_ros.io.receivers.decoder import ReceiverDecoder, records
from insgps_ros.io.receivers.sim import TcpStreamer, Timed, open_pty, pty_writer
from insgps_ros.io.receivers.sources import open_source, parse_source
from insgps_ros.io.receivers.stream import MAX_UBX_PAYLOAD_BYTES, iter_frames
from insgps_ros.params.gps_parser import load_gps_parser
from insgps_ros.params.spec import ConfigError


def test_source_specs() -> None:
    assert parse_source("serial:/dev/ttyACM0") == ("serial", "/dev/ttyACM0")
    assert parse_source("tcp:192.168.1.5:2000") == ("tcp", "192.168.1.5:2000")
    assert parse_source("ntrip") == ("ntrip", "")
    for bad in ("serial:", "tcp:host", "tcp:host:99999", "udp:x:1", "/dev/ttyUSB0"):
        with pytest.raises(DataError, match=f"source {bad!r} not understood"):
            parse_source(bad)


def test_config_sections() -> None:
    assert MAX_UBX_PAYLOAD_BYTES >= 16 + 32 * 255      # RXM-RAWX with 255 signals
    load_gps_parser()
    with pytest.raises(ConfigError,
                       match=r"gps_parser.yaml: gps_parser: key 'remote_source': source 'usb0' not "):
        load_gps_parser(overrides={"remote_source": "usb0"})


def test_serial_source_on_a_pty(receivers_dir: Path) -> None:
    """A pty stands in for a USB receiver: LiveSerial waits across read timeouts, ends on close."""
    data = (receivers_dir / "ubx" / "pygpsdata-MIXED.log").read_bytes()
    fd, path = open_pty()
    source = open_source(f"serial:{path}", 115200, 0.05, 10.0)
    got = bytearray()

    def reader() -> None:
        while chunk := source.read(4096):
            got.extend(chunk)

    thread = threading.Thread(target=reader, daemon=True)
    thread.start()
    write = pty_writer(fd)
    for i in range(0, len(data), 1000):
        write(data[i:i + 1000])
    deadline = threading.Event()
    while len(got) < len(data) and not deadline.wait(0.05):
        pass
    source.close()
    thread.join(5)
    os.close(fd)
    assert bytes(got) == data


def test_tcp_source(receivers_dir: Path) -> None:
    path = receivers_dir / "rtcm3" / "GMSD7_20121014.rtcm3"
    data = path.read_bytes()
    with path.open("rb") as fh:
        frames = [f.raw for f in iter_frames(fh, parse=False)]
    messages = [Timed(i * 1_000_000, f, "rtcm") for i, f in enumerate(frames)]
    streamer = TcpStreamer(messages, realtime_factor=100.0).start()
    host, port = streamer.address
    source = open_source(f"tcp:{host}:{port}", 115200, 0.05, 10.0)
    decoder = ReceiverDecoder()
    got = list(records(source, decoder=decoder))
    source.close()
    assert decoder.frames.stats.frames["rtcm3"] == len(frames) == 1143
    assert got and len(data) - decoder.frames.stats.bytes_in < 1100     # all but the cut last frame


def test_missing_things_are_reported() -> None:
    with pytest.raises(DataError, match=r"/nonexistent/x\.ubx: cannot open receiver log"):
        open_source("file:/nonexistent/x.ubx", 115200, 0.05, 10.0)
    with pytest.raises(DataError, match="serial port /dev/nonexistent"):
        open_source("serial:/dev/nonexistent", 115200, 0.05, 10.0)


def test_receivers_cli_on_a_log(receivers_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["receivers", str(receivers_dir / "ubx" / "pygpsdata-BADCK2.log")]) == 0
    out = capsys.readouterr().out
    assert "frames_ubx: 25" in out and "ubx_bad_checksum: 1" in out
    assert main(["receivers", "file:/nonexistent.ubx"]) == 1
