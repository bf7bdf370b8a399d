"""Receiver byte sources named in config: ``serial:PORT``, ``tcp:HOST:PORT``, ``ntrip``, ``file:PATH``.

Everything opens to an object with ``read(n)`` (and ``close()``) for the decoders, so a serial port,
a pty, a TCP receiver port, an NTRIP caster and a log file share one code path (DESIGN.md, io
layer). ``read`` returns ``b""`` only at the end of the data: a serial port's read timeout is not
an end, so the serial source keeps reading until :meth:`LiveSerial.close`.

Config: ``config/receivers.yaml``, sections ``receiver_stream`` (framing limits) and ``gps_parser``
(which source each receiver role uses, baud rates).
"""

from __future__ import annotations

import socket
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from insgps_ros.io.errors import DataError
from insgps_ros.params.spec import ConfigError, ParamSpec, default_config, load_params

STREAM_NODE = "receiver_stream"
STREAM_SPECS = (
    ParamSpec("max_ubx_payload_bytes", int, 8192, "longest UBX payload accepted (bytes)", 16, 65535),
    ParamSpec("max_nmea_bytes", int, 512, "longest NMEA sentence accepted (bytes)", 82, 4096),
    ParamSpec("read_chunk_bytes", int, 4096, "bytes asked from the source per read", 1),
    ParamSpec("leap_seconds", int, 18, "GPS - UTC (s) until the receiver reports it", 0, 100),
    ParamSpec("connect_timeout_s", float, 10.0, "TCP source connect timeout (s)", 0.01),
)
PARSER_NODE = "gps_parser"
PARSER_SPECS = (
    ParamSpec("remote_source", str, "serial:/dev/ttyACM0", "vehicle receiver source"),
    ParamSpec("remote_baud", int, 460800, "vehicle receiver baud rate", 1200),
    ParamSpec("master_source", str, "ntrip", "base station source"),
    ParamSpec("master_baud", int, 115200, "base receiver baud rate (serial sources)", 1200),
    ParamSpec("heading_source", str, "", "moving-base heading receiver source (empty: none)"),
    ParamSpec("heading_baud", int, 460800, "heading receiver baud rate", 1200),
    ParamSpec("serial_timeout_s", float, 0.05, "serial read timeout: the latency added to a frame (s)",
              0.001, 5.0),
)


@dataclass(frozen=True)
class StreamSettings:
    max_ubx_payload_bytes: int = 8192
    max_nmea_bytes: int = 512
    read_chunk_bytes: int = 4096
    leap_seconds: int = 18
    connect_timeout_s: float = 10.0


def load_stream_settings(path: Path | None = None, overrides: dict[str, Any] | None = None) -> StreamSettings:
    return StreamSettings(**load_params(path or default_config("receivers.yaml"), STREAM_NODE, STREAM_SPECS,
                                        overrides))


def load_parser_settings(path: Path | None = None, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The ``gps_parser`` section, each source spec checked for its form."""
    path = path or default_config("receivers.yaml")
    params = load_params(path, PARSER_NODE, PARSER_SPECS, overrides)
    for key in ("remote_source", "master_source", "heading_source"):
        if params[key]:
            try:
                parse_source(params[key])
            except DataError as err:
                raise ConfigError(f"{path}: {PARSER_NODE}: key {key!r}: {err}") from err
    return params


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

    def read(self, n: int) -> bytes:
        try:
            return self._file.read(n) or b""
        except OSError as err:
            raise DataError(f"{self.name}: {err}") from err

    def close(self) -> None:
        self._file.close()
        self._sock.close()


class _NtripSource:
    def __init__(self) -> None:
        from insgps_ros.io.receivers.ntrip import NtripClient, load_ntrip_config

        self._client = NtripClient(load_ntrip_config())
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

    def read(self, n: int) -> bytes:
        return self._fh.read(n)

    def close(self) -> None:
        self._fh.close()


def open_source(spec: str, baud: int = 115200, timeout_s: float = 0.05,
                connect_timeout_s: float = 10.0) -> ByteSource:
    """Open a source named by ``spec`` (see module docstring); ``timeout_s``: serial read timeout."""
    kind, target = parse_source(spec)
    if kind == "serial":
        return LiveSerial(target, baud, timeout_s)
    if kind == "tcp":
        host, _, port = target.rpartition(":")
        return _SocketSource(host, int(port), connect_timeout_s)
    if kind == "ntrip":
        return _NtripSource()
    return _FileSource(target)
