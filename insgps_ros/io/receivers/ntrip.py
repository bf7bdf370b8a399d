"""NTRIP client (revision 1 and 2): a base station's RTCM 3 from a caster over TCP, with reconnection.

Protocol (NTRIP 1.0, RTCM 10410.0; NTRIP 2.0, RTCM 10410.1):

- rev 1: ``GET /MOUNT HTTP/1.0`` with ``User-Agent: NTRIP ...`` and Basic authorisation; the caster
  answers ``ICY 200 OK`` and the data follow as they come. ``SOURCETABLE 200 OK`` instead means the
  mountpoint is unknown (the table is the answer).
- rev 2: ``GET /MOUNT HTTP/1.1`` with ``Host``, ``Ntrip-Version: Ntrip/2.0``; the caster answers
  ``HTTP/1.1 200 OK`` with headers, normally ``Transfer-Encoding: chunked`` (decoded here); a
  ``Content-Type: gnss/sourcetable`` answer again means an unknown mountpoint.
- GGA upload (for network / VRS casters): the client's position as an NMEA GGA line, sent after the
  request and then every ``gga_interval_s`` (rev 2 also sends it in the ``Ntrip-GGA`` header).

Errors: a refused login (401) and an unknown mountpoint are final (:class:`NtripError`: retrying
cannot help); a refused or dropped connection, a bad answer, or no data for ``read_timeout_s`` is
retried after a back-off that grows by ``backoff_factor`` from ``backoff_initial_s`` to
``backoff_max_s`` and resets once a connection has delivered data. All timing lives in
config/gps_parser.yaml (the ``ntrip_*`` keys, :mod:`insgps_ros.params.gps_parser`).
"""

from __future__ import annotations

import base64
import datetime as dt
import logging
import math
import socket
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from insgps_ros.io.errors import DataError
from insgps_ros.io.receivers.stream import nmea_checksum

log = logging.getLogger(__name__)

class NtripError(DataError):
    """The caster refused the request in a way retrying cannot fix (login, unknown mountpoint)."""


class _RetryError(Exception):
    """A transient failure: reconnect after the back-off."""


@dataclass(frozen=True)
class NtripConfig:
    """An NTRIP client's settings (config/gps_parser.yaml ``ntrip_*``); no GGA position: NaN."""

    host: str
    port: int
    mountpoint: str
    username: str
    password: str
    version: int
    user_agent: str
    connect_timeout_s: float
    read_timeout_s: float
    backoff_initial_s: float
    backoff_max_s: float
    backoff_factor: float
    max_attempts: int
    gga_interval_s: float
    gga_lat_deg: float
    gga_lon_deg: float
    gga_height_m: float
    recv_bytes: int

    @property
    def where(self) -> str:
        return f"ntrip://{self.host}:{self.port}/{self.mountpoint}"


def gga_sentence(lat_deg: float, lon_deg: float, height_m: float, utc: dt.datetime | None = None,
                 talker: str = "GP") -> str:
    """An NMEA GGA line (with CR LF) for a position: fix quality 1, 12 satellites, HDOP 1.0."""
    utc = utc or dt.datetime.now(dt.UTC)
    lat_abs, lon_abs = abs(lat_deg), abs(lon_deg)
    lat = f"{int(lat_abs):02d}{(lat_abs % 1) * 60:08.5f},{'N' if lat_deg >= 0 else 'S'}"
    lon = f"{int(lon_abs):03d}{(lon_abs % 1) * 60:08.5f},{'E' if lon_deg >= 0 else 'W'}"
    body = (f"{talker}GGA,{utc:%H%M%S}.{utc.microsecond // 10000:02d},{lat},{lon},1,12,1.0,"
            f"{height_m:.3f},M,0.000,M,,")
    return f"${body}*{nmea_checksum(body.encode('ascii')):02X}\r\n"


class ChunkedDecoder:
    """Incremental HTTP/1.1 chunked transfer decoding (RFC 9112 section 7.1)."""

    def __init__(self, where: str = "") -> None:
        self._buf = bytearray()
        self._remaining = 0             # bytes of the current chunk still to come
        self._need_crlf = False
        self.finished = False
        self.where = where

    def feed(self, data: bytes) -> bytes:
        """Payload bytes contained in ``data``; raises ``_RetryError`` on a malformed chunk header."""
        self._buf += data
        out = bytearray()
        while self._buf and not self.finished:
            if self._remaining:
                take = bytes(self._buf[:self._remaining])
                del self._buf[:len(take)]
                self._remaining -= len(take)
                out += take
                self._need_crlf = self._remaining == 0
                continue
            if self._need_crlf:
                if len(self._buf) < 2:
                    break
                if self._buf[:2] != b"\r\n":
                    raise _RetryError(f"{self.where}: chunk not followed by CRLF")
                del self._buf[:2]
                self._need_crlf = False
                continue
            end = self._buf.find(b"\r\n")
            if end < 0:
                if len(self._buf) > 256:
                    raise _RetryError(f"{self.where}: chunk size line longer than 256 bytes")
                break
            size_text = bytes(self._buf[:end]).split(b";", 1)[0].strip()
            try:
                size = int(size_text, 16)
            except ValueError as err:
                raise _RetryError(f"{self.where}: bad chunk size {size_text!r}") from err
            del self._buf[:end + 2]
            if size == 0:
                self.finished = True    # the caster ended the stream
            self._remaining = size
        return bytes(out)


@dataclass
class NtripStats:
    connections: int = 0
    failed_attempts: int = 0
    bytes_received: int = 0
    gga_sent: int = 0
    last_error: str = ""
    errors: list[str] = field(default_factory=list)


class NtripClient:
    """Yields the caster's data (:meth:`chunks`) or serves it as a ``read(n)`` stream (:meth:`stream`).

    ``gga_source``: returns the current GGA line to upload (e.g. from the receiver's own fixes);
    by default the fixed position of the config, if given. :meth:`stop` ends :meth:`chunks` from
    another thread.
    """

    def __init__(self, config: NtripConfig, gga_source: Callable[[], str | None] | None = None) -> None:
        if not config.host or not config.mountpoint:
            raise NtripError(f"{config.where}: host and mountpoint are required")
        self.config = config
        self.stats = NtripStats()
        self._stop = threading.Event()
        self._gga_source = gga_source or self._fixed_gga

    def _fixed_gga(self) -> str | None:
        c = self.config
        if math.isfinite(c.gga_lat_deg) and math.isfinite(c.gga_lon_deg):
            return gga_sentence(c.gga_lat_deg, c.gga_lon_deg, c.gga_height_m)
        return None

    def stop(self) -> None:
        self._stop.set()

    # ------------------------------------------------------------------ requests
    def _request(self, gga: str | None) -> bytes:
        c = self.config
        lines = [f"GET /{c.mountpoint} HTTP/{'1.1' if c.version == 2 else '1.0'}",
                 f"User-Agent: {c.user_agent}"]
        if c.version == 2:
            lines += [f"Host: {c.host}:{c.port}", "Ntrip-Version: Ntrip/2.0", "Connection: close"]
            if gga:
                lines.append(f"Ntrip-GGA: {gga.strip()}")
        if c.username:
            token = base64.b64encode(f"{c.username}:{c.password}".encode()).decode("ascii")
            lines.append(f"Authorization: Basic {token}")
        return ("\r\n".join(lines) + "\r\n\r\n").encode("ascii")

    def _connect(self) -> tuple[socket.socket, bytes, ChunkedDecoder | None]:
        """Connect and read the answer; returns the socket, data already received, the dechunker."""
        c = self.config
        try:
            sock = socket.create_connection((c.host, c.port), timeout=c.connect_timeout_s)
        except OSError as err:
            raise _RetryError(f"{c.where}: cannot connect: {err}") from err
        try:
            gga = self._gga_source() if c.gga_interval_s > 0 else None
            sock.sendall(self._request(gga))
            if gga and c.version == 1:
                sock.sendall(gga.encode("ascii"))
            if gga:
                self.stats.gga_sent += 1
            head = bytearray()
            while True:
                if c.version == 1 and b"\r\n" in head and head.startswith(b"ICY 200"):
                    break
                if b"\r\n\r\n" in head:
                    break
                if len(head) > 16384:
                    raise _RetryError(f"{c.where}: answer header longer than 16 kB")
                data = sock.recv(c.recv_bytes)
                if not data:
                    raise _RetryError(f"{c.where}: connection closed during the answer "
                                 f"({bytes(head[:80])!r})")
                head += data
            if head.startswith(b"SOURCETABLE") or b"gnss/sourcetable" in head.lower():
                head += self._rest_of_table(sock, head)
            return sock, *self._answer(bytes(head))
        except NtripError:
            sock.close()
            raise
        except (_RetryError, OSError) as err:
            sock.close()
            if isinstance(err, _RetryError):
                raise
            raise _RetryError(f"{c.where}: {err}") from err

    def _rest_of_table(self, sock: socket.socket, head: bytearray) -> bytes:
        """Read a source table to its end (it names the mountpoints the error message lists)."""
        more = bytearray()
        while b"ENDSOURCETABLE" not in head + more and len(more) < 65536:
            try:
                data = sock.recv(self.config.recv_bytes)
            except OSError:
                break
            if not data:
                break
            more += data
        return bytes(more)

    def _answer(self, head: bytes) -> tuple[bytes, ChunkedDecoder | None]:
        c = self.config
        status_line, _, rest = head.partition(b"\r\n")
        status = status_line.decode("latin-1").strip()
        if status.startswith("ICY 200"):
            return rest, None
        if status.startswith("SOURCETABLE"):
            raise NtripError(f"{c.where}: mountpoint {c.mountpoint!r} unknown; caster offers "
                             f"{_mountpoints(rest)}")
        headers_blob, _, body = head.partition(b"\r\n\r\n")
        headers = {}
        for line in headers_blob.split(b"\r\n")[1:]:
            name, _, value = line.decode("latin-1").partition(":")
            headers[name.strip().lower()] = value.strip()
        parts = status.split(None, 2)
        code = int(parts[1]) if len(parts) > 1 and parts[1].isdigit() else 0
        if code == 401:
            raise NtripError(f"{c.where}: login refused (401) for user {c.username!r}")
        if code == 404:
            raise NtripError(f"{c.where}: mountpoint {c.mountpoint!r} not found (404)")
        if code != 200:
            raise _RetryError(f"{c.where}: caster answered {status!r}")
        if "sourcetable" in headers.get("content-type", ""):
            raise NtripError(f"{c.where}: mountpoint {c.mountpoint!r} unknown; caster offers "
                             f"{_mountpoints(body)}")
        if "chunked" in headers.get("transfer-encoding", "").lower():
            dechunk = ChunkedDecoder(c.where)
            return dechunk.feed(body), dechunk
        return body, None

    # ------------------------------------------------------------------ streaming
    def chunks(self) -> Iterator[bytes]:
        """The caster's data as it arrives, reconnecting until :meth:`stop` or a final error."""
        c = self.config
        delay = c.backoff_initial_s
        failures = 0
        while not self._stop.is_set():
            delivered = False
            try:
                sock, first, dechunk = self._connect()
                self.stats.connections += 1
                log.info("%s: connected (NTRIP %d)", c.where, c.version)
                try:
                    if first:
                        delivered = True
                        self.stats.bytes_received += len(first)
                        yield first
                    for data in self._receive(sock, dechunk):
                        delivered = True
                        self.stats.bytes_received += len(data)
                        yield data
                finally:
                    sock.close()
                raise _RetryError(f"{c.where}: caster closed the stream")
            except _RetryError as err:
                if self._stop.is_set():
                    break
                if delivered:
                    delay, failures = c.backoff_initial_s, 0
                failures += 1
                self.stats.failed_attempts += 1
                self.stats.last_error = str(err)
                self.stats.errors.append(str(err))
                if c.max_attempts and failures >= c.max_attempts:
                    raise NtripError(f"{c.where}: giving up after {failures} failed attempts; "
                                     f"last: {err}") from err
                log.warning("%s; reconnecting in %.1f s", err, delay)
                self._stop.wait(delay)
                delay = min(max(delay, 1e-3) * c.backoff_factor, c.backoff_max_s)

    def _receive(self, sock: socket.socket, dechunk: ChunkedDecoder | None) -> Iterator[bytes]:
        c = self.config
        last_data = time.monotonic()
        next_gga = time.monotonic() + c.gga_interval_s if c.gga_interval_s > 0 else math.inf
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_gga:
                gga = self._gga_source()
                if gga:
                    sock.sendall(gga.encode("ascii"))
                    self.stats.gga_sent += 1
                next_gga = now + c.gga_interval_s
            wait = min(c.read_timeout_s - (now - last_data), next_gga - now, 0.5)
            sock.settimeout(max(wait, 1e-3))
            try:
                data = sock.recv(c.recv_bytes)
            except TimeoutError:
                if time.monotonic() - last_data >= c.read_timeout_s:
                    raise _RetryError(f"{c.where}: no data for {c.read_timeout_s:.1f} s") from None
                continue
            except OSError as err:
                raise _RetryError(f"{c.where}: {err}") from err
            if not data:
                return
            last_data = time.monotonic()
            if dechunk is not None:
                data = dechunk.feed(data)
                if dechunk.finished:
                    if data:
                        yield data
                    return
            if data:
                yield data

    def stream(self) -> NtripStream:
        return NtripStream(self)


class NtripStream:
    """``read(n)`` over an :class:`NtripClient` for the frame decoders; ``b""`` once stopped."""

    def __init__(self, client: NtripClient) -> None:
        self._chunks = client.chunks()
        self._buf = bytearray()

    def read(self, n: int) -> bytes:
        while not self._buf:
            try:
                self._buf += next(self._chunks)
            except StopIteration:
                return b""
        out = bytes(self._buf[:n])
        del self._buf[:n]
        return out


def _mountpoints(table: bytes) -> list[str]:
    names = []
    for line in table.decode("latin-1").splitlines():
        fields = line.split(";")
        if fields[0] == "STR" and len(fields) > 1:
            names.append(fields[1])
    return names
