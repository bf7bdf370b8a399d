"""Receiver byte sources named in config: ``serial:PORT``, ``tcp:HOST:PORT``, ``ntrip``, ``file:PATH``.

Everything opens to an object with ``read(n)`` (and ``close()``) for the decoders, so a serial port,
a pty, a TCP receiver port, an NTRIP caster and a log file share one code path (DESIGN.md, io
layer). ``read`` returns ``b""`` only at the end of the data: a serial port's read timeout is not
an end, so the serial source keeps reading until :meth:`LiveSerial.close`.

Which source each receiver role uses, baud rates and timeouts: config/gps_parser.yaml
(:mod:`insgps_ros.params.gps_parser`).
"""

from __future__ import annotations

import contextlib
import socket
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from insgps_ros.io.errors import DataError

if TYPE_CHECKING:
    from insgps_ros.io.receivers.ntrip import NtripConfig

class ByteSource(Protocol):
    def read(self, n: int, /) -> bytes: ...

    def close(self) -> None: ...


def parse_source(spec: str) -> tuple[str, str]:
    """``(kind, target)`` of a source spec; DataError naming the spec when malformed."""
    kind, _, target = spec.partition(":")
    if kind == "ntrip" and not target:
        return kind, ""
    if kind in ("serial", "file") and target:
        return kind, target
    if kind == "tcp":
        host, _, port = target.rpartition(":")
        if host and port.isdigit() and 0 < int(port) < 65536:
            return kind, target
    raise DataError(f"source {spec!r} not understood; "
                    "expected serial:PORT, tcp:HOST:PORT, ntrip or file:PATH")


class LiveSerial:
    """A pyserial port whose ``read`` waits for data (a timeout is not the end of the stream)."""

    def __init__(self, port: str, baud: int, timeout_s: float) -> None:
        import serial

        try:
            self._port = serial.Serial(port, baudrate=baud, timeout=timeout_s)
        except (serial.SerialException, OSError) as err:
            raise DataError(f"serial port {port} at {baud} baud: {err}") from err
        self.name = port
        self._closed = threading.Event()
        self._reading = threading.Lock()

    def read(self, n: int) -> bytes:
        import serial

        with self._reading:             # close() waits for a read in progress (one timeout at most)
            while not self._closed.is_set():
                try:
                    data = self._port.read(n)
                except (serial.SerialException, OSError) as err:
                    raise DataError(f"serial port {self.name}: {err}") from err
                if data:
                    return bytes(data)
        return b""

    def close(self) -> None:
        self._closed.set()
        with self._reading:
            self._port.close()


class _SocketSource:
    def __init__(self, host: str, port: int, connect_timeout_s: float) -> None:
        try:
            self._sock = socket.create_connection((host, port), timeout=connect_timeout_s)
        except OSError as err:
            raise DataError(f"tcp:{host}:{port}: {err}") from err
        self._sock.settimeout(None)
        self._file: socket.SocketIO = self._sock.makefile("rb", buffering=0)  # read(n): what is there
        self.name = f"tcp:{host}:{port}"
        self._closed = threading.Event()

    def read(self, n: int) -> bytes:
        try:
            return self._file.read(n) or b""
        except (OSError, ValueError) as err:
            if self._closed.is_set():       # closed under a read (a timer, another thread): the end
                return b""
            raise DataError(f"{self.name}: {err}") from err

    def close(self) -> None:
        self._closed.set()
        with contextlib.suppress(OSError):
            self._sock.shutdown(socket.SHUT_RDWR)     # wakes a blocked read with b""
        self._file.close()
        self._sock.close()


class _NtripSource:
    def __init__(self, config: NtripConfig) -> None:
        from insgps_ros.io.receivers.ntrip import NtripClient

        self._client = NtripClient(config)
        self._stream = self._client.stream()
        self.name = self._client.config.where

    def read(self, n: int) -> bytes:
        return self._stream.read(n)

    def close(self) -> None:
        self._client.stop()


class _FileSource:
    def __init__(self, path: str) -> None:
        try:
            self._fh = Path(path).open("rb")  # noqa: SIM115 -- held open until close()
        except OSError as err:
            raise DataError(f"{path}: cannot open receiver log: {err}") from err
        self.name = path
        self._lock = threading.Lock()

    def read(self, n: int) -> bytes:
        with self._lock:                    # close() waits for a read in progress
            return b"" if self._fh.closed else self._fh.read(n)

    def close(self) -> None:
        with self._lock:
            self._fh.close()


def open_source(spec: str, baud: int, timeout_s: float, connect_timeout_s: float,
                ntrip: NtripConfig | None = None) -> ByteSource:
    """Open a source named by ``spec`` (see module docstring); ``timeout_s``: serial read timeout,
    ``ntrip``: the client settings of an ``ntrip`` source."""
    kind, target = parse_source(spec)
    if kind == "serial":
        return LiveSerial(target, baud, timeout_s)
    if kind == "tcp":
        host, _, port = target.rpartition(":")
        return _SocketSource(host, int(port), connect_timeout_s)
    if kind == "ntrip":
        if ntrip is None:
            raise DataError(f"source {spec!r}: no NTRIP client settings given")
        return _NtripSource(ntrip)
    return _FileSource(target)
