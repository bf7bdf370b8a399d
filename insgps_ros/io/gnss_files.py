"""One entry point for GNSS files that users bring: RINEX, UBX, RTCM 3 (and recognising NMEA).

:func:`sniff_format` decides by content, not by the file name: a RINEX header label (also inside
gzip/bzip2/zip/.Z compression and Hatanaka compact RINEX), or the framing of receiver protocols,
counted over the first 64 KiB by the streams' frame decoder (:mod:`insgps_ros.io.receivers.stream`:
each frame's checksum verified, UBX Fletcher-8, RTCM 3 CRC-24Q, NMEA XOR). A log holding several
protocols is classed by the binary protocol that fills the most bytes; NMEA (often interleaved in
binary logs, and without raw data) only when no verified binary frame is found.

The loaders dispatch on that format: RINEX goes to :mod:`insgps_ros.io.rinex`; UBX and RTCM 3 go to
``insgps_ros.io.receivers.logs`` (imported only when needed). NMEA carries no raw observations or
ephemerides and is refused for those, with the file named.
"""

from __future__ import annotations

import importlib
from collections import Counter
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from insgps_ros.io.errors import DataError
from insgps_ros.io.receivers.stream import FrameDecoder, Protocol
from insgps_ros.io.rinex import read_nav_file, read_obs, read_obs_header
from insgps_ros.io.rinex.source import open_rinex_text
from insgps_ros.nav.gnss.propagation import KlobucharCoefficients
from insgps_ros.nav.gnss.types import Ephemeris, GnssSystem, GpsEphemeris, ObservationEpoch, ReceiverRole

FORMATS = ("rinex_obs", "rinex_nav", "ubx", "rtcm3", "nmea", "unknown")
_SNIFF_BYTES = 64 * 1024
_COMPRESSED_MAGIC = (b"\x1f\x8b", b"\x1f\x9d", b"BZh", b"PK\x03\x04")


def sniff_format(path: str | Path) -> str:
    """One of :data:`FORMATS`, decided by content. DataError if the file cannot be read."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            head = f.read(_SNIFF_BYTES)
    except OSError as err:
        raise DataError(f"{path}: cannot read: {err}") from err
    rinex = _rinex_kind(path, head)
    if rinex is not None:
        return rinex
    covered = _frame_bytes(head)
    ubx, rtcm3 = covered[Protocol.UBX], covered[Protocol.RTCM3]
    if ubx or rtcm3:
        return "ubx" if ubx >= rtcm3 else "rtcm3"
    return "nmea" if covered[Protocol.NMEA] else "unknown"


def _rinex_kind(path: Path, head: bytes) -> str | None:
    if head.startswith(_COMPRESSED_MAGIC):
        try:
            with open_rinex_text(path) as lines:
                first = [line for _, line in zip(range(5), lines, strict=False)]
        except DataError:
            return None
    else:
        first = head[:2048].decode("latin-1").splitlines()[:5]
    for line in first:
        if not line.strip():
            continue
        label = line[60:80].strip()
        if label == "CRINEX VERS   / TYPE":
            return "rinex_obs"
        if label == "RINEX VERSION / TYPE":
            kind = line[20:21].upper()
            if kind == "O":
                return "rinex_obs"
            if kind in ("N", "G", "H"):
                return "rinex_nav"
        return None
    return None


def _frame_bytes(data: bytes) -> Counter[Protocol]:
    """Bytes in checksum-verified frames of each protocol: the stream's own frame decoder."""
    decoder = FrameDecoder(parse=False, name="sniff")
    covered: Counter[Protocol] = Counter()
    for frame in [*decoder.feed(data), *decoder.flush()]:
        covered[frame.protocol] += len(frame.raw)
    return covered


def _receiver_logs(path: Path, fmt: str) -> Any:
    try:
        return importlib.import_module("insgps_ros.io.receivers.logs")
    except ModuleNotFoundError as err:
        if err.name != "insgps_ros.io.receivers.logs":
            raise
        raise DataError(f"{path}: {fmt} files are not supported yet "
                        "(insgps_ros.io.receivers.logs is missing)") from err


def _refuse(path: Path, fmt: str, what: str) -> DataError:
    if fmt == "nmea":
        return DataError(f"{path}: NMEA holds no {what} (only receiver solutions)")
    return DataError(f"{path}: format {fmt!r} holds no {what} (expected RINEX, UBX or RTCM 3)")


def load_observation_epochs(path: str | Path, role: ReceiverRole, receiver_id: str = "",
                            systems: Iterable[GnssSystem] | None = None,
                            signals: Mapping[GnssSystem, Iterable[str]] | None = None
                            ) -> Iterator[ObservationEpoch]:
    """Stream the observation epochs of a RINEX observation file or a UBX / RTCM 3 log.

    ``systems``: decode only these systems' satellites from RINEX (None: all); ``signals``: all
    observables of these signals of a system and only the carrier phase of its others (system ->
    codes such as ``"1C"``; a system not named: all); logs give all.
    """
    path = Path(path)
    fmt = sniff_format(path)
    if fmt == "rinex_obs":
        return read_obs(path, role, receiver_id, systems=systems, signals=signals)
    if fmt in ("ubx", "rtcm3"):
        epochs: Iterator[ObservationEpoch] = _receiver_logs(path, fmt).observation_epochs(
            path, role, receiver_id)
        return epochs
    raise _refuse(path, fmt, "observations")


def load_gps_ephemerides(path: str | Path) -> list[GpsEphemeris]:
    """The GPS broadcast ephemerides of a RINEX navigation file or a UBX / RTCM 3 log."""
    return [e for e in load_ephemerides(path, "GPS ephemerides")
            if isinstance(e, GpsEphemeris) and e.system is GnssSystem.GPS]


def load_ephemerides(path: str | Path, what: str = "ephemerides") -> list[Ephemeris]:
    """Every ephemeris (GPS, Galileo, BeiDou Kepler sets with ``system`` set, GLONASS state
    vectors) of a RINEX navigation file or a UBX / RTCM 3 log."""
    path = Path(path)
    fmt = sniff_format(path)
    if fmt == "rinex_nav":
        nav = read_nav_file(path)
        return [*nav.all_ephemerides, *nav.galileo_fnav]   # F/NAV: where I/NAV is absent
    if fmt in ("ubx", "rtcm3"):
        ephemerides: list[Ephemeris] = _receiver_logs(path, fmt).gps_ephemerides(path)
        return ephemerides
    raise _refuse(path, fmt, what)


def load_log_broadcast(path: str | Path) -> tuple[list[Ephemeris], KlobucharCoefficients | None]:
    """Every ephemeris of a UBX / RTCM 3 log and the Klobuchar set of its last GPS LNAV subframe 4
    page 18 (None when it holds none); a RINEX navigation file is refused here."""
    path = Path(path)
    fmt = sniff_format(path)
    if fmt not in ("ubx", "rtcm3"):
        raise _refuse(path, fmt, "ephemerides")
    ephemerides, page18 = _receiver_logs(path, fmt).broadcast(path)
    iono = None if page18 is None else KlobucharCoefficients(page18.klobuchar_alpha, page18.klobuchar_beta)
    return list(ephemerides), iono


def load_station_position(path: str | Path) -> npt.NDArray[np.float64] | None:
    """The station's ECEF position in metres: RINEX header APPROX POSITION XYZ, or what a UBX /
    RTCM 3 log reports (RTCM 1005/1006); None when the file gives none."""
    path = Path(path)
    fmt = sniff_format(path)
    if fmt == "rinex_obs":
        return read_obs_header(path).approx_position_e_m
    if fmt in ("ubx", "rtcm3"):
        position: npt.NDArray[np.float64] | None = _receiver_logs(path, fmt).station_position(path)
        return position
    raise _refuse(path, fmt, "station position")
