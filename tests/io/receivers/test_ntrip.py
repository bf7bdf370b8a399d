"""NTRIP client against a small caster the test starts on loopback (real sockets, no mocks).

The caster serves the real base-station stream testglo.rtcm3 (RTCM 1004/1012/1019/1020/1005) in
pieces; the tests decode what the client receives and compare it frame by frame with the file.
"""

from __future__ import annotations

import base64
import contextlib
import io
import socket
import socketserver
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import pytest

from insgps_ros.io.receivers.ntrip import (
    ChunkedDecoder,
    NtripClient,
    NtripConfig,
    NtripError,
    gga_sentence,
)
from insgps_ros.io.receivers.stream import iter_frames, nmea_checksum
from insgps_ros.params.gps_parser import load_gps_parser
from insgps_ros.params.spec import ConfigError

SOURCETABLE = (b"STR;BASE;Test;RTCM 3.0;1004(1),1005(10);2;GPS;TEST;USA;40.0;-105.0;0;0;x;none;B;N;0;\r\n"
               b"STR;OTHER;Other;RTCM 3.2;1077(1);2;GPS;TEST;USA;40.0;-105.0;0;0;x;none;B;N;0;\r\n"
               b"ENDSOURCETABLE\r\n")


@dataclass
class CasterState:
    data: bytes
    version: int = 2
    user: str = "rover"
    password: str = "secret"
    piece: int = 700
    drop_after: list[int] = field(default_factory=list)    # bytes per connection before hanging up
    stall_first: bool = False
    position: int = 0
    connections: int = 0
    gga: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)


class _Handler(socketserver.BaseRequestHandler):
    def handle(self) -> None:
        state: CasterState = self.server.state  # type: ignore[attr-defined]
        sock: socket.socket = self.request
        sock.settimeout(5)
        head = b""
        while b"\r\n\r\n" not in head:
            data = sock.recv(1024)
            if not data:
                return
            head += data
        request, _, extra = head.partition(b"\r\n\r\n")
        text = request.decode()
        with state.lock:
            state.requests.append(text)
            state.connections += 1
            number = state.connections
        self._collect_gga(state, extra)
        lines = text.split("\r\n")
        mount = lines[0].split()[1].lstrip("/")
        headers = {k.strip().lower(): v.strip() for k, _, v in (line.partition(":") for line in lines[1:])}
        if "ntrip-gga" in headers:
            state.gga.append(headers["ntrip-gga"])
        token = base64.b64encode(f"{state.user}:{state.password}".encode()).decode()
        v2 = headers.get("ntrip-version") == "Ntrip/2.0"
        if mount != "BASE":
            if v2:
                sock.sendall(b"HTTP/1.1 200 OK\r\nContent-Type: gnss/sourcetable\r\n\r\n" + SOURCETABLE)
            else:
                sock.sendall(b"SOURCETABLE 200 OK\r\nContent-Type: text/plain\r\n\r\n" + SOURCETABLE)
            return
        if headers.get("authorization") != f"Basic {token}":
            sock.sendall(b"HTTP/1.1 401 Unauthorized\r\nWWW-Authenticate: Basic realm=\"/BASE\"\r\n\r\n"
                         if v2 else b"ERROR - Bad Password\r\n")
            return
        sock.sendall(b"HTTP/1.1 200 OK\r\nContent-Type: gnss/data\r\nTransfer-Encoding: chunked\r\n\r\n"
                     if v2 else b"ICY 200 OK\r\n")
        if state.stall_first and number == 1:
            time.sleep(1.5)                 # no data: the client must time out and reconnect
            return
        budget = state.drop_after[number - 1] if number - 1 < len(state.drop_after) else None
        sent = 0
        sock.settimeout(0.001)
        while state.position < len(state.data) and (budget is None or sent < budget):
            size = min(state.piece, len(state.data) - state.position,
                       budget - sent if budget is not None else state.piece)
            with state.lock:
                piece = state.data[state.position:state.position + size]
                state.position += size
            sent += size
            sock.sendall(f"{size:x}\r\n".encode() + piece + b"\r\n" if v2 else piece)
            with contextlib.suppress(TimeoutError, BlockingIOError):
                self._collect_gga(state, sock.recv(4096))
            time.sleep(0.002)
        if budget is None and v2:
            sock.sendall(b"0\r\n\r\n")
        time.sleep(0.05)

    @staticmethod
    def _collect_gga(state: CasterState, data: bytes) -> None:
        for line in data.decode("ascii", "replace").splitlines():
            if line.startswith("$"):
                state.gga.append(line)


@pytest.fixture
def caster(receivers_dir: Path) -> Iterator[tuple[CasterState, int]]:
    state = CasterState(data=(receivers_dir / "rtcm3" / "testglo.rtcm3").read_bytes())
    server = socketserver.ThreadingTCPServer(("127.0.0.1", 0), _Handler)
    server.daemon_threads = True
    server.state = state  # type: ignore[attr-defined]
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield state, server.server_address[1]
    server.shutdown()
    server.server_close()


def config(port: int, **changes: object) -> NtripConfig:
    base = replace(load_gps_parser().ntrip, host="127.0.0.1", port=port, mountpoint="BASE", username="rover",
                   password="secret", version=2, connect_timeout_s=2.0, read_timeout_s=0.5,
                   backoff_initial_s=0.05, backoff_max_s=0.2, backoff_factor=2.0, max_attempts=6,
                   gga_interval_s=0.0)
    return replace(base, **changes)  # type: ignore[arg-type]


def receive_all(client: NtripClient, expected: int, deadline_s: float = 20.0) -> bytes:
    out = bytearray()
    t0 = time.monotonic()
    for chunk in client.chunks():
        out += chunk
        if len(out) >= expected or time.monotonic() - t0 > deadline_s:
            client.stop()
    return bytes(out)


def frames(data: bytes) -> list[bytes]:
    return [f.raw for f in iter_frames(io.BytesIO(data), parse=False)]


@pytest.mark.parametrize("version", [1, 2])
def test_stream_arrives_intact(caster: tuple[CasterState, int], version: int) -> None:
    state, port = caster
    client = NtripClient(config(port, version=version))
    got = receive_all(client, len(state.data))
    assert got == state.data
    assert frames(got) == frames(state.data) and len(frames(got)) == 429
    request = state.requests[0]
    assert request.startswith(f"GET /BASE HTTP/{'1.1' if version == 2 else '1.0'}\r\n")
    assert "User-Agent: NTRIP" in request and ("Ntrip-Version: Ntrip/2.0" in request) == (version == 2)


def test_reconnects_after_the_caster_hangs_up(caster: tuple[CasterState, int]) -> None:
    state, port = caster
    state.drop_after = [10_000, 5_003, 20_000]         # three connections end mid-stream
    client = NtripClient(config(port))
    got = receive_all(client, len(state.data))
    assert got == state.data                           # the caster resumed where it stopped
    assert state.connections == 4 and client.stats.connections == 4
    assert client.stats.failed_attempts == 3


def test_reconnects_when_no_data_arrives(caster: tuple[CasterState, int]) -> None:
    state, port = caster
    state.stall_first = True
    client = NtripClient(config(port, version=1))
    got = receive_all(client, len(state.data))
    assert got == state.data and state.connections >= 2
    assert any("no data for 0.5 s" in e for e in client.stats.errors)


@pytest.mark.parametrize("version", [1, 2])
def test_wrong_password_is_final(caster: tuple[CasterState, int], version: int) -> None:
    _, port = caster
    client = NtripClient(config(port, version=version, password="wrong"))
    if version == 2:
        with pytest.raises(NtripError, match=r"ntrip://127.0.0.1:\d+/BASE: login refused \(401\)"):
            list(client.chunks())
    else:   # rev 1 casters answer with free text: retried, then given up
        with pytest.raises(NtripError, match="giving up after 6 failed attempts"):
            list(client.chunks())


@pytest.mark.parametrize("version", [1, 2])
def test_unknown_mountpoint_lists_the_caster_offer(caster: tuple[CasterState, int], version: int) -> None:
    _, port = caster
    client = NtripClient(config(port, version=version, mountpoint="NOPE"))
    with pytest.raises(NtripError, match=r"mountpoint 'NOPE' unknown; caster offers \['BASE', 'OTHER'\]"):
        list(client.chunks())


def test_refused_connection_backs_off_then_gives_up() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]              # nothing listens here once closed
    client = NtripClient(config(port, max_attempts=4, backoff_initial_s=0.05, backoff_factor=2.0,
                                backoff_max_s=0.15))
    t0 = time.monotonic()
    with pytest.raises(NtripError, match=r"giving up after 4 failed attempts; last: .*cannot connect"):
        list(client.chunks())
    assert time.monotonic() - t0 >= 0.05 + 0.1 + 0.15 - 0.02   # waits between the attempts


@pytest.mark.parametrize("version", [1, 2])
def test_gga_upload(caster: tuple[CasterState, int], version: int) -> None:
    state, port = caster
    state.piece = 100                           # slow the stream so that several GGA go out
    client = NtripClient(config(port, version=version, gga_interval_s=0.2, gga_lat_deg=40.0966916,
                                gga_lon_deg=-105.1471665, gga_height_m=1580.0))
    receive_all(client, len(state.data))
    assert len(state.gga) >= 3 and client.stats.gga_sent >= 3
    for line in state.gga:
        body, _, checksum = line.strip().lstrip("$").partition("*")
        assert int(checksum, 16) == nmea_checksum(body.encode())
        assert ",4005.80150,N,10508.82999,W,1," in body


def test_gga_sentence_decodes_in_pynmeagps() -> None:
    from pynmeagps import NMEAReader

    msg = NMEAReader.parse(gga_sentence(-33.5, 151.25, 12.0).encode())
    assert (msg.lat, msg.lon, msg.alt) == (pytest.approx(-33.5), pytest.approx(151.25), 12.0)


def test_chunked_decoder_any_split() -> None:
    body = b"".join(f"{len(p):x}\r\n".encode() + p + b"\r\n" for p in (b"abc", b"\xd3\x00\x13" * 40, b"z"))
    body += b"0\r\n\r\n"
    for step in (1, 2, 3, 7, 1000):
        dec = ChunkedDecoder()
        out = b"".join(dec.feed(body[i:i + step]) for i in range(0, len(body), step))
        assert out == b"abc" + b"\xd3\x00\x13" * 40 + b"z" and dec.finished


def test_config_file_is_valid_and_checked() -> None:
    cfg = load_gps_parser().ntrip
    assert cfg.version in (1, 2) and cfg.backoff_max_s >= cfg.backoff_initial_s
    with pytest.raises(ConfigError,
                       match=r"gps_parser.yaml: gps_parser: key .ntrip_version.: value 3 not allowed"):
        load_gps_parser(overrides={"ntrip_version": 3})
    with pytest.raises(ConfigError, match=r"key 'ntrip_user_agent': value 'curl' not allowed"):
        load_gps_parser(overrides={"ntrip_user_agent": "curl"})
