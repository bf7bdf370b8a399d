"""RINEX 2.11 / 3.x header records (observation and navigation files).

A header record is 60 columns of content and a label in columns 61-80. Records this project uses
are parsed; others are ignored. Leading blank lines before "RINEX VERSION / TYPE" are skipped (some
writers emit one). Records are either essential (version, observation types, scale factors: data
cannot be read without them; a bad one is a DataError naming file and line) or informative
(interval, first/last observation time, leap seconds, antenna offsets, approximate position: a bad
one is logged, listed in :attr:`RinexHeader.warnings` and left unset, so the data are still read).

Observation-type records whose count disagrees with the codes actually listed: when more codes are
listed than counted the listed codes are used (the data lines follow them; georinex does the same),
when fewer are listed the header is refused.

Positions are WGS-84 ECEF metres (``_e_m``); times are GPS ns (:mod:`.timesys`).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from insgps_ros.io.errors import DataError
from insgps_ros.io.rinex import timesys
from insgps_ros.io.rinex.codes import rinex2_to_rinex3
from insgps_ros.nav.gnss.types import FloatArray

_log = logging.getLogger(__name__)

END_OF_HEADER = "END OF HEADER"
VERSION_LABEL = "RINEX VERSION / TYPE"
# RINEX 2.11/2.12 systems that a file may hold.
_RINEX2_SYSTEMS = "GREJSC"
_GLONASS_SLOT = re.compile(r"R\s?(\d{1,2})\s+([+-]?\s*\d+)")


@dataclass
class RinexHeader:
    """What the readers use from a RINEX header (observation or navigation)."""

    path: str
    version: float
    file_type: str                       # "O" observation, "N" navigation (RINEX 2: "N","G","H")
    system: str                          # "G","R","E","C","J","S","I" or "M" mixed (" " = GPS)
    marker_name: str = ""
    marker_number: str = ""
    receiver_type: str = ""
    antenna_type: str = ""
    approx_position_e_m: FloatArray | None = None
    antenna_delta_hen_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # RINEX 3 codes per system letter, in data-column order (RINEX 2: mapped codes, None where a
    # RINEX 2 type has no meaning for that system).
    obs_types: dict[str, list[str | None]] = field(default_factory=dict)
    obs_types_rinex2: list[str] = field(default_factory=list)
    scale_factors: dict[tuple[str, str], float] = field(default_factory=dict)
    interval_s: float | None = None
    time_system: str = "GPS"
    first_obs_gps_ns: int | None = None
    last_obs_gps_ns: int | None = None
    leap_seconds: int | None = None
    rcv_clock_offset_applied: bool = False
    glonass_k: dict[int, int] = field(default_factory=dict)    # slot -> frequency number
    signal_strength_unit: str = ""
    # RINEX 2 WAVELENGTH FACT L1/2: (default L1, L2) and per-satellite overrides ("G14": (1, 2)).
    wavelength_factors: tuple[int, int] = (1, 1)
    wavelength_factors_sat: dict[str, tuple[int, int]] = field(default_factory=dict)
    # Navigation headers: broadcast Klobuchar coefficients (s, s/sc, s/sc^2, s/sc^3 and s ...).
    klobuchar_alpha: tuple[float, float, float, float] | None = None
    klobuchar_beta: tuple[float, float, float, float] | None = None
    comments: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    end_line: int = 0                    # line number of END OF HEADER (1-based)

    @property
    def is_rinex3(self) -> bool:
        return self.version >= 3.0

    def scale_factor(self, system: str, code: str) -> float:
        """Divisor of the stored values of one observation code (SYS / SCALE FACTOR), 1 if none."""
        return self.scale_factors.get((system, code), self.scale_factors.get((system, "*"), 1.0))

    def signal_codes(self, system: str) -> list[str]:
        """RINEX 3 observation codes read for one system letter, without duplicates."""
        return list(dict.fromkeys(c for c in self.obs_types.get(system, []) if c is not None))


def _float(text: str) -> float:
    return float(text.strip().replace("D", "E").replace("d", "e"))


def _triplet(body: str) -> tuple[float, float, float]:
    """Three numbers of a 3F14.4 record; tolerates writers that shift the columns."""
    tokens = body[:60].split()
    if len(tokens) == 3:
        return _float(tokens[0]), _float(tokens[1]), _float(tokens[2])
    return _float(body[0:14]), _float(body[14:28]), _float(body[28:42])


class HeaderParser:
    """Applies header records, one line at a time, to a :class:`RinexHeader`.

    Used for the file header and for the header records that follow an epoch flag 3 or 4 in the
    observation data (they change the header from that epoch on).
    """

    def __init__(self, header: RinexHeader, log: bool = True) -> None:
        self.header = header
        self._log = log
        self._open_types: tuple[str, int, int] | None = None   # (system, declared count, line)
        self._open_scale: tuple[str, float, int] | None = None  # (system, factor, count left)
        self._wavelength_sats_left = 0
        self._wavelength_factor = (1, 1)

    def _error(self, line_no: int, message: str) -> DataError:
        return DataError(f"{self.header.path}:{line_no}: {message}")

    def _warn(self, line_no: int, label: str, text: str, err: Exception | str) -> None:
        message = (f"{self.header.path}:{line_no}: header record {label!r} unreadable "
                   f"({text.strip()!r}): {err}")
        if self._log:
            _log.warning(message)
        self.header.warnings.append(message)

    def apply(self, line: str, line_no: int) -> None:
        """Apply one header line. Raises DataError for a bad essential record."""
        label = line[60:80].strip()
        body = line[:60]
        h = self.header
        if label != "SYS / # / OBS TYPES" and label != "# / TYPES OF OBSERV":
            self.close_types(line_no)
        if label == "SYS / # / OBS TYPES":
            self._obs_types3(body, line_no)
        elif label == "# / TYPES OF OBSERV":
            self._obs_types2(body, line_no)
        elif label == "SYS / SCALE FACTOR":
            self._scale_factor(body, line_no)
        elif label == "MARKER NAME":
            h.marker_name = body.strip()
        elif label == "MARKER NUMBER":
            h.marker_number = body.strip()
        elif label == "REC # / TYPE / VERS":
            h.receiver_type = body[20:40].strip()
        elif label == "ANT # / TYPE":
            h.antenna_type = body[20:40].strip()
        elif label == "COMMENT":
            h.comments.append(body.rstrip())
        elif label == "APPROX POSITION XYZ":
            try:
                pos = np.array(_triplet(body))
            except ValueError as err:
                self._warn(line_no, label, body, err)
            else:
                # All zeros is the writers' way of saying "unknown".
                h.approx_position_e_m = pos if np.any(pos != 0.0) else None
        elif label == "ANTENNA: DELTA H/E/N":
            try:
                h.antenna_delta_hen_m = _triplet(body)
            except ValueError as err:
                self._warn(line_no, label, body, err)
        elif label == "INTERVAL":
            try:
                interval = _float(body[0:10])
            except ValueError as err:
                self._warn(line_no, label, body, err)
            else:
                h.interval_s = interval if interval > 0 else None
        elif label in ("TIME OF FIRST OBS", "TIME OF LAST OBS"):
            self._obs_time(label, body, line_no)
        elif label == "LEAP SECONDS":
            try:
                h.leap_seconds = int(body[0:6])
            except ValueError as err:
                self._warn(line_no, label, body, err)
        elif label == "RCV CLOCK OFFS APPL":
            h.rcv_clock_offset_applied = body[0:6].strip() == "1"
        elif label == "GLONASS SLOT / FRQ #":
            for slot, k in _GLONASS_SLOT.findall(body[3:]):
                h.glonass_k[int(slot)] = int(k.replace(" ", ""))
        elif label == "SIGNAL STRENGTH UNIT":
            h.signal_strength_unit = body[0:20].strip()
        elif label == "WAVELENGTH FACT L1/2":
            self._wavelength(body, line_no)
        elif label in ("ION ALPHA", "ION BETA"):
            self._klobuchar(label == "ION ALPHA", body, 2, label, line_no)
        elif label == "IONOSPHERIC CORR" and body[0:4] in ("GPSA", "GPSB"):
            self._klobuchar(body[0:4] == "GPSA", body, 5, label, line_no)

    def _klobuchar(self, alpha: bool, body: str, start: int, label: str, line_no: int) -> None:
        try:
            a, b, c, d = (_float(body[start + 12 * i:start + 12 * (i + 1)]) for i in range(4))
        except ValueError as err:
            self._warn(line_no, label, body, err)
            return
        if alpha:
            self.header.klobuchar_alpha = (a, b, c, d)
        else:
            self.header.klobuchar_beta = (a, b, c, d)

    # --- observation types -------------------------------------------------------------------
    def _obs_types3(self, body: str, line_no: int) -> None:
        system = body[0]
        # 13 codes per line at columns 8-10, 12-14, ... (fixed: "X1 " has a blank third column)
        codes = [c for c in (body[7 + 4 * i:10 + 4 * i].strip() for i in range(13)) if c]
        if system != " ":
            self.close_types(line_no)
            try:
                count = int(body[3:6])
            except ValueError as err:
                raise self._error(line_no, f"SYS / # / OBS TYPES: bad count {body[3:6]!r}") from err
            self.header.obs_types[system] = []
            self._open_types = (system, count, line_no)
        if self._open_types is None:
            raise self._error(line_no, "SYS / # / OBS TYPES continuation line without a system")
        for code in codes:
            if len(code) not in (2, 3) or not code[0].isalpha() or not code[1].isdigit():
                raise self._error(line_no, f"SYS / # / OBS TYPES: bad observation code {code!r}")
        self.header.obs_types[self._open_types[0]].extend(codes)

    def _obs_types2(self, body: str, line_no: int) -> None:
        count_text = body[0:6].strip()
        if count_text:
            self.close_types(line_no)
            try:
                count = int(count_text)
            except ValueError as err:
                raise self._error(line_no, f"# / TYPES OF OBSERV: bad count {count_text!r}") from err
            self.header.obs_types_rinex2 = []
            self._open_types = ("*", count, line_no)
        if self._open_types is None:
            raise self._error(line_no, "# / TYPES OF OBSERV continuation line without a count")
        for code in (body[10 + 6 * i:12 + 6 * i].strip() for i in range(9)):
            if not code:
                continue
            if len(code) != 2 or not code[1].isdigit():
                raise self._error(line_no, f"# / TYPES OF OBSERV: bad observation type {code!r}")
            self.header.obs_types_rinex2.append(code)

    def close_types(self, line_no: int) -> None:
        """Check the observation-type list just finished against its declared count."""
        if self._open_types is None:
            return
        system, count, start = self._open_types
        self._open_types = None
        h = self.header
        listed = h.obs_types_rinex2 if system == "*" else h.obs_types[system]
        label = "# / TYPES OF OBSERV" if system == "*" else f"SYS / # / OBS TYPES ({system})"
        if len(listed) < count:
            raise self._error(start, f"{label}: declares {count} types but lists only "
                                     f"{len(listed)} {[c for c in listed]}")
        if len(listed) > count:
            message = (f"{h.path}:{start}: {label}: declares {count} types but lists {len(listed)}; "
                       "using the listed types")
            if self._log:
                _log.warning(message)
            h.warnings.append(message)
        if system == "*":
            # RINEX 2 types apply to every system: satellites of a system other than the file's
            # declared one are read too (some single-system files hold them).
            h.obs_types = {s: [rinex2_to_rinex3(t, s) for t in h.obs_types_rinex2]
                           for s in _RINEX2_SYSTEMS}

    def _scale_factor(self, body: str, line_no: int) -> None:
        system = body[0]
        if system != " ":
            try:
                factor = float(body[2:6])
                count = int(body[8:10]) if body[8:10].strip() else 0
            except ValueError as err:
                raise self._error(line_no, f"SYS / SCALE FACTOR: bad factor/count {body[2:10]!r}") from err
            if factor <= 0:
                raise self._error(line_no, f"SYS / SCALE FACTOR: factor {factor} must be positive")
            codes = body[10:60].split()
            if count == 0:   # applies to all observation types of the system
                self.header.scale_factors[(system, "*")] = factor
                self._open_scale = None
                return
            self._open_scale = (system, factor, count)
        elif self._open_scale is not None:
            codes = body[10:60].split()
        else:
            raise self._error(line_no, "SYS / SCALE FACTOR continuation line without a system")
        system, factor, left = self._open_scale
        for code in codes:
            self.header.scale_factors[(system, code)] = factor
        left -= len(codes)
        self._open_scale = (system, factor, left) if left > 0 else None

    def _wavelength(self, body: str, line_no: int) -> None:
        try:
            l1 = int(body[0:6])
            l2 = int(body[6:12]) if body[6:12].strip() else 0
            nsat = int(body[12:18]) if body[12:18].strip() else 0
        except ValueError as err:
            self._warn(line_no, "WAVELENGTH FACT L1/2", body, err)
            return
        if nsat == 0:
            self.header.wavelength_factors = (l1, l2)
            return
        for sat in re.findall(r"[A-Z ]\d\d", body[18:60]):
            sat_id = ("G" if sat[0] == " " else sat[0]) + sat[1:]
            self.header.wavelength_factors_sat[sat_id] = (l1, l2)

    def _obs_time(self, label: str, body: str, line_no: int) -> None:
        h = self.header
        # 5I6,F13.7,5X,A3 -- but writers shift the columns, so read by tokens.
        tokens = body[:60].split()
        system = tokens.pop() if tokens and tokens[-1].isalpha() else ""
        if label == "TIME OF FIRST OBS":
            if system:
                h.time_system = system
            else:   # compulsory in mixed files; default by file system otherwise
                h.time_system = timesys.DEFAULT_TIME_SYSTEM.get(h.system, "GPS")
            if h.time_system not in timesys.KNOWN_TIME_SYSTEMS:
                raise self._error(line_no, f"TIME OF FIRST OBS: unknown time system {system!r}")
        try:
            if len(tokens) != 6:
                raise ValueError(f"expected 6 time fields, found {len(tokens)}")
            y, mo, d, hh, mm = (int(t) for t in tokens[:5])
            ns = timesys.to_gps_ns(y, mo, d, hh, mm, timesys.seconds_text_to_ns(tokens[5]),
                                   h.time_system)
        except ValueError as err:
            self._warn(line_no, label, body, err)
            return
        if label == "TIME OF FIRST OBS":
            h.first_obs_gps_ns = ns
        else:
            h.last_obs_gps_ns = ns


def _version_record(line: str, path: str, line_no: int) -> RinexHeader:
    if line[60:80].strip() != VERSION_LABEL:
        raise DataError(f"{path}:{line_no}: not a RINEX file: expected {VERSION_LABEL!r} in columns "
                        f"61-80, found {line.rstrip()[:80]!r}")
    try:
        version = float(line[0:20].split()[0])
    except (ValueError, IndexError) as err:
        raise DataError(f"{path}:{line_no}: RINEX VERSION / TYPE: bad version {line[0:20]!r}") from err
    file_type = line[20:21].upper()
    system = line[40:41].upper() if len(line) > 40 else " "
    if version < 3 and file_type == "N":
        system = "G"
    elif version < 3 and file_type == "G":
        system = "R"
    elif version < 3 and file_type == "H":
        system = "S"
    return RinexHeader(path=path, version=version, file_type=file_type, system=system)


def parse_header(lines: Iterable[str], path: str | Path,
                 log: bool = True) -> tuple[RinexHeader, Iterator[str], int]:
    """Read the header from a line stream (``log=False``: keep warnings in the header only).

    Returns the header, the same stream positioned after END OF HEADER, and the number of lines
    consumed. Raises DataError (file and line) for a missing/bad version record, a bad essential
    record, or a file that ends inside the header.
    """
    path = str(path)
    stream = iter(lines)
    line_no = 0
    header: RinexHeader | None = None
    parser: HeaderParser | None = None
    for line in stream:
        line_no += 1
        if header is None:
            if not line.strip():
                continue   # blank line(s) before the version record
            header = _version_record(line, path, line_no)
            parser = HeaderParser(header, log)
            continue
        assert parser is not None
        if line[60:80].strip() == END_OF_HEADER:
            parser.close_types(line_no)
            header.end_line = line_no
            return header, stream, line_no
        parser.apply(line, line_no)
    if header is None:
        raise DataError(f"{path}: empty file (no RINEX VERSION / TYPE record)")
    raise DataError(f"{path}:{line_no}: file ends inside the header (no END OF HEADER record)")
