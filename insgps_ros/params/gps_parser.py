"""Node ``gps_parser`` (config/gps_parser.yaml): receiver sources, serial and TCP, the NTRIP client.

Framing limits are protocol facts (:mod:`insgps_ros.io.receivers.stream`), not parameters; GPS -
UTC comes from the receiver or the leap-second table of :mod:`insgps_ros.nav.gpstime`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from insgps_ros.io.errors import DataError
from insgps_ros.io.receivers.ntrip import NtripConfig
from insgps_ros.io.receivers.sources import parse_source
from insgps_ros.params.files import config_path
from insgps_ros.params.recording import RECORDER_WAIT_SPECS
from insgps_ros.params.spec import Params, ParamSpec, load_node

NODE = "gps_parser"
FILE = "gps_parser.yaml"
ROLES = ("remote", "master", "heading")

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("remote_source", str, "", "vehicle receiver: serial:PORT, tcp:HOST:PORT, ntrip or file:PATH"),
    ParamSpec("remote_baud", int, "bit/s", "vehicle receiver baud rate", 1200),
    ParamSpec("master_source", str, "", "base station source (same forms)"),
    ParamSpec("master_baud", int, "bit/s", "base receiver baud rate (serial sources)", 1200),
    ParamSpec("heading_source", str, "", "moving-base heading receiver source (empty: none)"),
    ParamSpec("heading_baud", int, "bit/s", "heading receiver baud rate", 1200),
    ParamSpec(
        "serial_timeout_s", float, "s", "serial read timeout: the latency added to a frame", 0.001, 5.0
    ),
    ParamSpec("read_chunk_bytes", int, "byte", "bytes asked from a source per read", 1),
    ParamSpec("connect_timeout_s", float, "s", "tcp: source connect timeout", 0.01),
    ParamSpec(
        "reconnect_delay_s", float, "s", "gps_parser node: wait before reopening a source that failed", 0.01
    ),
    ParamSpec("ntrip_host", str, "", "NTRIP caster host name or address"),
    ParamSpec("ntrip_port", int, "", "NTRIP caster TCP port", 1, 65535),
    ParamSpec("ntrip_mountpoint", str, "", "mountpoint (stream) name"),
    ParamSpec("ntrip_username", str, "", "user name (empty: no authorisation header)"),
    ParamSpec("ntrip_password", str, "", "password"),
    ParamSpec("ntrip_version", int, "", "NTRIP revision", choices=(1, 2)),
    ParamSpec("ntrip_user_agent", str, "", "User-Agent header (must start with NTRIP)"),
    ParamSpec("ntrip_connect_timeout_s", float, "s", "TCP connect and answer timeout", 0.01),
    ParamSpec("ntrip_read_timeout_s", float, "s", "reconnect when no data arrives for this long", 0.01),
    ParamSpec("ntrip_backoff_initial_s", float, "s", "first reconnection delay", 0.0),
    ParamSpec("ntrip_backoff_max_s", float, "s", "longest reconnection delay", 0.0),
    ParamSpec("ntrip_backoff_factor", float, "", "delay growth per failed attempt", 1.0),
    ParamSpec(
        "ntrip_max_attempts", int, "", "give up after this many failed attempts in a row (0: never)", 0
    ),
    ParamSpec("ntrip_gga_interval_s", float, "s", "send the position as GGA every ... s (0: never)", 0.0),
    ParamSpec(
        "ntrip_gga_fixed_position", bool, "", "send the position below in GGA (else the rover's fixes)"
    ),
    ParamSpec(
        "ntrip_gga_position_deg_deg_m",
        list,
        "deg, deg, m",
        "position sent in GGA: [lat, lon, ellipsoidal height]",
        length=3,
    ),
    ParamSpec("ntrip_recv_bytes", int, "byte", "socket read size", 1),
    *RECORDER_WAIT_SPECS,
)


@dataclass(frozen=True)
class ReceiverPort:
    """Where one receiver role's bytes come from."""

    source: str  # "" : the role has no receiver
    baud: int


@dataclass(frozen=True)
class GpsParserSettings:
    remote: ReceiverPort
    master: ReceiverPort
    heading: ReceiverPort
    serial_timeout_s: float
    read_chunk_bytes: int
    connect_timeout_s: float
    ntrip: NtripConfig
    reconnect_delay_s: float

    def port(self, role: str) -> ReceiverPort:
        ports: dict[str, ReceiverPort] = {
            "remote": self.remote,
            "master": self.master,
            "heading": self.heading,
        }
        return ports[role]


def build_ntrip(p: Params) -> NtripConfig:
    agent = p.text("ntrip_user_agent")
    if not agent.startswith("NTRIP"):
        raise p.error(
            "ntrip_user_agent", f"value {agent!r} not allowed; NTRIP casters expect it to start with 'NTRIP'"
        )
    lat, lon, height = p.numbers("ntrip_gga_position_deg_deg_m")
    if not p.flag("ntrip_gga_fixed_position"):
        lat, lon, height = math.nan, math.nan, 0.0
    elif not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 360.0):
        raise p.error(
            "ntrip_gga_position_deg_deg_m",
            f"value {[lat, lon, height]!r} not allowed; latitude -90..90 deg, longitude -180..360 deg",
        )
    return NtripConfig(
        host=p.text("ntrip_host"),
        port=p.integer("ntrip_port"),
        mountpoint=p.text("ntrip_mountpoint"),
        username=p.text("ntrip_username"),
        password=p.text("ntrip_password"),
        version=p.integer("ntrip_version"),
        user_agent=agent,
        connect_timeout_s=p.number("ntrip_connect_timeout_s"),
        read_timeout_s=p.number("ntrip_read_timeout_s"),
        backoff_initial_s=p.number("ntrip_backoff_initial_s"),
        backoff_max_s=p.number("ntrip_backoff_max_s"),
        backoff_factor=p.number("ntrip_backoff_factor"),
        max_attempts=p.integer("ntrip_max_attempts"),
        gga_interval_s=p.number("ntrip_gga_interval_s"),
        gga_lat_deg=lat,
        gga_lon_deg=lon,
        gga_height_m=height,
        recv_bytes=p.integer("ntrip_recv_bytes"),
    )


def build(p: Params) -> GpsParserSettings:
    ports = {}
    for role in ROLES:
        source = p.text(f"{role}_source")
        if source:
            try:
                parse_source(source)
            except DataError as err:
                raise p.error(f"{role}_source", str(err)) from err
        ports[role] = ReceiverPort(source, p.integer(f"{role}_baud"))
    return GpsParserSettings(
        ports["remote"],
        ports["master"],
        ports["heading"],
        p.number("serial_timeout_s"),
        p.integer("read_chunk_bytes"),
        p.number("connect_timeout_s"),
        build_ntrip(p),
        p.number("reconnect_delay_s"),
    )


def load_gps_parser(
    path: Path | None = None, overrides: Mapping[str, object] | None = None
) -> GpsParserSettings:
    """Sources, timeouts and NTRIP client of ``path`` (default config/gps_parser.yaml)."""
    return build(load_node(path or config_path(FILE), NODE, SPECS, overrides))
