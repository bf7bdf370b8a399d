"""Simulated receivers: the GPS simulator's observables as real UBX and RTCM 3 byte streams.

The vehicle receiver speaks UBX — TIM-TP (once a second, announcing the next PPS edge), RXM-RAWX,
NAV-PVT (the true position and velocity: the simulated receiver "solves" perfectly), NAV-RELPOSNED
(moving-base heading from a heading source, with white noise of the configured sigma) and RXM-SFRBX
(LNAV subframes 1-3 of each observed satellite, repeated every ``ephemeris_interval_s``). The base
speaks RTCM 3 — MSM4..7, 1005 every ``station_interval_s``, 1019 every ``ephemeris_interval_s``.

Every message carries its output time: the epoch plus ``output_latency_s`` (what a real receiver
adds before the bytes leave it). :func:`stream_paced` writes them at that pace (scaled by
``realtime_factor``) to any ``write(bytes)`` sink: a pty (:func:`open_pty`, read with pyserial like a
serial port) or TCP clients (:class:`TcpStreamer`). Decoding the stream gives back the simulated
observables to their quantization (tests/io/receivers/test_receiver_sim.py).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import socket
import threading
import time
import tty
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from insgps_ros.io.receivers import rtcm3_encode, ubx_encode
from insgps_ros.nav.gnss.types import FloatArray, GpsEphemeris, ObservationEpoch
from insgps_ros.nav.gpstime import NS_PER_S

log = logging.getLogger(__name__)

@dataclass(frozen=True)
class SimReceiverConfig:
    """What the simulated receivers send and when (config/receiver_sim.yaml, loaded by
    :mod:`insgps_ros.params.receiver_sim`); epoch rate and observable errors are the GPS
    simulator's (config/gnss_sim.yaml)."""

    realtime_factor: float
    msm_type: int
    station_id: int
    ephemeris_interval_s: float
    station_interval_s: float
    output_latency_s: float
    time_pulse: bool
    nav_pvt: bool
    relposned_baseline_m: float
    relposned_sigma_deg: float
    relposned_min_speed_mps: float
    seed: int
    tcp_host: str
    base_position_deg_deg_m: tuple[float, float, float]
    vehicle_offset_enu_m: tuple[float, float, float]
    vehicle_velocity_enu_mps: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Timed:
    """Bytes a receiver emits at ``out_ns`` (GPS time), and what they are."""

    out_ns: int
    data: bytes
    what: str


HeadingSource = Callable[[int], tuple[float, float] | None]   # gps_ns -> (heading, pitch) rad or None


def _latency_ns(cfg: SimReceiverConfig) -> int:
    return round(cfg.output_latency_s * NS_PER_S)


def _latest(ephemerides: Sequence[GpsEphemeris], prn: int, gps_ns: int) -> GpsEphemeris | None:
    """The data set a receiver would broadcast at ``gps_ns``: nearest toe among those of the PRN."""
    candidates = [e for e in ephemerides if e.prn == prn]
    return min(candidates, key=lambda e: abs(e.toe_gps_ns - gps_ns)) if candidates else None


def vehicle_stream(epochs: Sequence[ObservationEpoch], pos_e: Sequence[FloatArray],
                   vel_e: Sequence[FloatArray],
                   ephemerides: Sequence[GpsEphemeris], cfg: SimReceiverConfig,
                   heading: HeadingSource | None = None) -> list[Timed]:
    """UBX of the vehicle receiver for the simulated ``epochs`` (true ``pos_e``/``vel_e`` per epoch)."""
    latency = _latency_ns(cfg)
    rng = np.random.default_rng(cfg.seed)
    lnav = ubx_encode.LnavTransmitter()
    out: list[Timed] = []
    last_second = None
    last_eph_ns: int | None = None
    for epoch, pos, vel in zip(epochs, pos_e, vel_e, strict=True):
        t = epoch.gps_ns
        second = t // NS_PER_S
        if cfg.time_pulse and second != last_second:
            out.append(Timed(second * NS_PER_S, ubx_encode.tim_tp((second + 1) * NS_PER_S), "TIM-TP"))
            last_second = second
        if last_eph_ns is None or t - last_eph_ns >= cfg.ephemeris_interval_s * NS_PER_S:
            last_eph_ns = t
            for prn in sorted({o.prn for o in epoch.observations if o.system.name == "GPS"}):
                eph = _latest(ephemerides, prn, t)
                if eph is not None:
                    out += [Timed(t + latency, f, "RXM-SFRBX") for f in lnav.frames(eph, t)]
        out.append(Timed(t + latency, ubx_encode.rxm_rawx(epoch), "RXM-RAWX"))
        if cfg.nav_pvt:
            out.append(Timed(t + latency, ubx_encode.nav_pvt(t, pos, vel, len(epoch.observations)),
                             "NAV-PVT"))
        if cfg.relposned_baseline_m > 0 and epoch.observations:  # no satellites (a tunnel): no heading
            attitude = heading(t) if heading is not None else _course(pos, vel, cfg.relposned_min_speed_mps)
            if attitude is not None:
                sigma = math.radians(cfg.relposned_sigma_deg)
                noisy = attitude[0] + (rng.normal(0.0, sigma) if sigma > 0 else 0.0)
                out.append(Timed(t + latency, ubx_encode.nav_relposned(
                    t, noisy % (2 * math.pi), attitude[1], cfg.relposned_baseline_m, max(sigma, 1e-5)),
                    "NAV-RELPOSNED"))
    out.sort(key=lambda m: m.out_ns)            # stable: keeps the order within one output time
    return out


def _course(pos_e: Any, vel_e: Any, min_speed_mps: float) -> tuple[float, float] | None:
    from insgps_ros.nav import earth

    lat, lon, _ = earth.ecef_to_geodetic(np.asarray(pos_e, dtype=np.float64))
    east, north, up = earth.dcm_e_l(lat, lon).T @ np.asarray(vel_e, dtype=np.float64)
    speed = math.hypot(east, north)
    if speed < min_speed_mps:
        return None
    return math.atan2(east, north) % (2 * math.pi), math.atan2(up, speed)


def base_stream(epochs: Sequence[ObservationEpoch], station_pos_e: Sequence[float] | FloatArray,
                ephemerides: Sequence[GpsEphemeris], cfg: SimReceiverConfig) -> list[Timed]:
    """RTCM 3 of the base station: MSM per epoch, 1005 and 1019 at their intervals."""
    latency = _latency_ns(cfg)
    msm = rtcm3_encode.MsmEncoder(cfg.msm_type, cfg.station_id)
    out: list[Timed] = []
    last_station: int | None = None
    last_eph: int | None = None
    for epoch in epochs:
        t = epoch.gps_ns
        if last_station is None or t - last_station >= cfg.station_interval_s * NS_PER_S:
            last_station = t
            out.append(Timed(t + latency, rtcm3_encode.encode_1005(cfg.station_id, station_pos_e), "1005"))
        if last_eph is None or t - last_eph >= cfg.ephemeris_interval_s * NS_PER_S:
            last_eph = t
            for prn in sorted({o.prn for o in epoch.observations if o.system.name == "GPS"}):
                eph = _latest(ephemerides, prn, t)
                if eph is not None:
                    out.append(Timed(t + latency, rtcm3_encode.encode_1019(eph), "1019"))
        out.append(Timed(t + latency, msm.encode(epoch), f"107{cfg.msm_type}"))
    return out


def stream_paced(messages: Iterable[Timed], write: Callable[[bytes], None], realtime_factor: float = 1.0,
                 stop: threading.Event | None = None) -> int:
    """Write each message when its output time comes (relative to the first); returns bytes written."""
    stop = stop or threading.Event()
    items = list(messages)
    if not items:
        return 0
    wall0 = time.monotonic()
    t0 = items[0].out_ns
    written = 0
    for item in items:
        due = wall0 + (item.out_ns - t0) / NS_PER_S / realtime_factor
        delay = due - time.monotonic()
        if delay > 0 and stop.wait(delay):
            break
        if stop.is_set():
            break
        write(item.data)
        written += len(item.data)
    return written


def open_pty() -> tuple[int, str]:
    """A pseudo-terminal in raw mode: write to the returned fd, open the path like a serial port."""
    master, slave = os.openpty()
    tty.setraw(slave)                       # no echo, no CR/LF translation: binary-safe
    path = os.ttyname(slave)
    os.close(slave)                         # the reader opens the path itself
    return master, path


def pty_writer(fd: int) -> Callable[[bytes], None]:
    def write(data: bytes) -> None:
        view = memoryview(data)
        while view:
            n = os.write(fd, view)
            view = view[n:]
    return write


class TcpStreamer:
    """Serves paced messages to every TCP client connected at the time (like a receiver's TCP port)."""

    def __init__(self, messages: Sequence[Timed], host: str = "127.0.0.1", port: int = 0,
                 realtime_factor: float = 1.0, wait_for_client_s: float = 10.0) -> None:
        self.messages = list(messages)
        self.realtime_factor = realtime_factor
        self.wait_for_client_s = wait_for_client_s
        self._server = socket.create_server((host, port))
        self.address = self._server.getsockname()[:2]
        self._clients: list[socket.socket] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._first_client = threading.Event()
        self.bytes_sent = 0
        self._threads = [threading.Thread(target=self._accept, daemon=True),
                         threading.Thread(target=self._stream, daemon=True)]

    def start(self) -> TcpStreamer:
        for thread in self._threads:
            thread.start()
        return self

    def _accept(self) -> None:
        self._server.settimeout(0.2)
        while not self._stop.is_set():
            try:
                client, _ = self._server.accept()
            except TimeoutError:
                continue
            except OSError:
                break
            with self._lock:
                self._clients.append(client)
            self._first_client.set()

    def _write(self, data: bytes) -> None:
        with self._lock:
            for client in list(self._clients):
                try:
                    client.sendall(data)
                except OSError as err:
                    log.info("TCP client dropped: %s", err)
                    self._clients.remove(client)
                    client.close()
        self.bytes_sent += len(data)

    def _stream(self) -> None:
        self._first_client.wait(self.wait_for_client_s)
        stream_paced(self.messages, self._write, self.realtime_factor, self._stop)
        self.close()

    def join(self, timeout: float | None = None) -> None:
        self._threads[1].join(timeout)

    def close(self) -> None:
        self._stop.set()
        with self._lock:
            for client in self._clients:
                with contextlib.suppress(OSError):      # the client may be gone already
                    client.shutdown(socket.SHUT_RDWR)
                client.close()
            self._clients.clear()
        self._server.close()
