"""RINEX 2.11 / 3.x navigation files -> GPS LNAV ephemerides (:class:`GpsEphemeris`).

Record layout (RINEX 3.04 table A6, RINEX 2.11 table A4): an epoch line (satellite, time of clock,
af0 af1 af2) and seven "broadcast orbit" lines of four D19.12 numbers:

==  ===========  ==========  ===========  ==========
1   IODE         Crs         Delta n      M0
2   Cuc          e           Cus          sqrt(A)
3   Toe          Cic         OMEGA0       Cis
4   i0           Crc         omega        OMEGA DOT
5   IDOT         L2 codes    GPS week     L2 P flag
6   accuracy     health      TGD          IODC
7   Tx time      fit interval
==  ===========  ==========  ===========  ==========

Numbers may use ``D`` or ``E`` exponents and omit the leading zero. Records are found by their
first line (a satellite id in column 1; continuation lines start with blanks), so records of
other systems, whatever their length (GLONASS/SBAS 4 lines, GLONASS 3.05 5 lines), are read past.

Rules (decided here, tested in tests/io/rinex):

- GPS records become ``ephemerides``; GPS, Galileo and BeiDou records (RINEX 3) become
  ``all_ephemerides`` (:class:`GpsEphemeris` with ``system`` set). Galileo: I/NAV records only
  (data source bit 0 or 2), BGD(E1,E5b) as the
  group delay, the E1-B health bits, SISA as the accuracy, fit 4 h; F/NAV records (data source bit
  1, E5a users) go to ``galileo_fnav`` with the E1/E5a clock, (f_E1/f_E5a)^2 BGD(E1,E5a) as the
  E5a group delay and the E5a health bits. BeiDou: epoch, week and toe
  in BDT, TGD1 (B1I), SatH1, AODE/AODC, fit 4 h. GLONASS (RINEX 3 table A10, RINEX 2.11 table
  A11, files of type "G"): :class:`GlonassEphemeris` in ``all_ephemerides``; epoch (tb) in UTC,
  -tau_n, +gamma_n, message frame time (seconds of the UTC week; RINEX 2 writers also write
  seconds of the day), state vector and luni-solar acceleration in km, km/s, km/s^2, health,
  frequency channel (-7..+6; RINEX 3.05 keeps the 4th orbit line of status flags, read past), age;
  a channel outside -7..+6 is an unreadable record. QZSS, SBAS, IRNSS records are counted per
  system under ``stats.ignored``.
- A GPS record with a missing line or an unreadable number in a field the orbit needs is skipped
  and counted with its line (``strict=True`` raises instead). Spare fields are not read.
- GPS week (continuous in RINEX, but some writers write it modulo 1024) is resolved to the full
  week nearest the record's time of clock; the time of clock is GPS time.
- Fit interval: RINEX gives hours; 0 or blank means unknown -> 4 h (the IS-GPS-200 normal value);
  a value of 1 from writers that copy the subframe-2 fit flag -> 6 h (the shortest "more than
  4 hours" interval).
- Transmission time 0.9999e9 (RINEX 3 "unknown") or blank -> -1.
- Exact duplicates (same PRN, toe week/time, IODE, IODC and identical elements — merged files repeat
  records) are kept once, counted as ignored.
- RINEX 4 navigation files are refused (different record structure).
"""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass, field

from insgps_ros.io.errors import DataError
from insgps_ros.io.rinex import timesys
from insgps_ros.io.rinex.cursor import LineCursor
from insgps_ros.io.rinex.header import RinexHeader, parse_header
from insgps_ros.io.rinex.source import Source, open_rinex_text, source_name
from insgps_ros.io.rinex.stats import ReadStats
from insgps_ros.nav.gnss.ephemeris import E1_E5A_RATIO_SQ
from insgps_ros.nav.gnss.types import (
    BDT_MINUS_GPS_WEEKS,
    Ephemeris,
    GlonassEphemeris,
    GnssSystem,
    GpsEphemeris,
)
from insgps_ros.nav.gpstime import NS_PER_S, NS_PER_WEEK, leap_seconds_at, to_week_tow

_FIELD = 19
_GPS_ORBIT_LINES = 7
_UNKNOWN_TX_TIME_S = 9.0e8   # RINEX 3: 0.9999e9 when the transmission time is unknown
_SYSTEM_NAMES = {s.rinex_letter: s.name for s in GnssSystem}
_KEPLER_SYSTEMS = {"G": GnssSystem.GPS, "E": GnssSystem.GALILEO, "C": GnssSystem.BEIDOU,
                   "R": GnssSystem.GLONASS}
_GLONASS_ORBIT_LINES = 3
_GLONASS_CHANNELS = range(-7, 7)       # ICD GLONASS 2008 3.3.1.1 (k = -7..+6)
_KM = 1.0e3
_GAL_INAV_SOURCES = 0b1000000101       # data source bits 0 (I/NAV E1-B), 2 (I/NAV E5b), 9 (BGDs E1,E5b)
_GAL_E1B_HEALTH_BITS = 0b111           # E1-B data validity and signal health (RINEX 3.04 A8); E5a: bits 3-5
# E5a single-frequency users: dt(E5a) = dt(E1,E5a) - (f_E1 / f_E5a)^2 BGD(E1,E5a) (OS SIS ICD 5.1.5);
# ephemeris.for_signal turns it back into BGD(E1,E5a) for E1 users of an F/NAV set
_E1_E5A_RATIO_SQ = E1_E5A_RATIO_SQ


@dataclass
class NavResult:
    """What :func:`read_nav_file` found: the GPS ephemerides, the header, the counts."""

    ephemerides: list[GpsEphemeris]
    header: RinexHeader
    stats: ReadStats
    # Broadcast Klobuchar coefficients (GPSA/GPSB, RINEX 2 ION ALPHA/BETA), when given.
    klobuchar_alpha: tuple[float, float, float, float] | None = None
    klobuchar_beta: tuple[float, float, float, float] | None = None
    ignored_by_system: dict[str, int] = field(default_factory=dict)
    # GPS, Galileo I/NAV, BeiDou and GLONASS ephemerides (``ephemerides`` holds the GPS ones only)
    all_ephemerides: list[Ephemeris] = field(default_factory=list)
    # Galileo F/NAV sets (E5a users; ``nav_message`` "F/NAV"), kept apart: they share IODnav and
    # toe with the I/NAV sets that E1 users need
    galileo_fnav: list[GpsEphemeris] = field(default_factory=list)


# The GPS record as a table: GpsEphemeris field, line (0 = epoch line), slot (0-3), RINEX name,
# integer. The week, fit interval and transmission time have rules of their own (_gps_record).
_GPS_FIELDS: tuple[tuple[str, int, int, str, bool], ...] = (
    ("af0_s", 0, 0, "af0", False), ("af1_sps", 0, 1, "af1", False),
    ("af2_sps2", 0, 2, "af2", False),
    ("iode", 1, 0, "IODE", True), ("crs_m", 1, 1, "Crs", False),
    ("delta_n_radps", 1, 2, "Delta n", False), ("m0_rad", 1, 3, "M0", False),
    ("cuc_rad", 2, 0, "Cuc", False), ("eccentricity", 2, 1, "e", False),
    ("cus_rad", 2, 2, "Cus", False), ("sqrt_a_sqrtm", 2, 3, "sqrt(A)", False),
    ("toe_s", 3, 0, "Toe", False), ("cic_rad", 3, 1, "Cic", False),
    ("omega0_rad", 3, 2, "OMEGA0", False), ("cis_rad", 3, 3, "Cis", False),
    ("i0_rad", 4, 0, "i0", False), ("crc_m", 4, 1, "Crc", False),
    ("omega_rad", 4, 2, "omega", False), ("omega_dot_radps", 4, 3, "OMEGA DOT", False),
    ("idot_radps", 5, 0, "IDOT", False),
    ("ura_m", 6, 0, "SV accuracy", False), ("health", 6, 1, "SV health", True),
    ("tgd_s", 6, 2, "TGD", False), ("iodc", 6, 3, "IODC", True),
)


def _number(text: str) -> float:
    """A RINEX nav number ("-.839701388031D-03", " 5.1536E+03"); ValueError if unreadable."""
    s = text.strip().replace("D", "E").replace("d", "e")
    if not s:
        raise ValueError("blank")
    value = float(s)
    if not math.isfinite(value):
        raise ValueError(f"not finite: {text!r}")
    return value


@dataclass(frozen=True)
class _Record:
    """One navigation record with its first line decoded: satellite number, epoch, column starts.

    RINEX 3: ``Xnn yyyy mm dd hh mm ss`` then the clock fields from column 23, orbit fields from
    column 4; RINEX 2: ``nn yy mm dd hh mm ss.s`` then column 22, orbit fields from column 3. The
    epoch is calendar fields in the record's own time scale (GPS, GST, BDT or UTC for GLONASS).
    """

    lines: list[str]
    system: GnssSystem
    prn: int
    year: int
    month: int
    day: int
    hour: int
    minute: int
    sec_ns: int
    clock_start: int
    orbit_start: int

    @classmethod
    def decode(cls, lines: list[str], rinex3: bool, system: GnssSystem, orbit_lines: int) -> _Record:
        """Check the line count and decode the first line; ValueError naming what is wrong."""
        if len(lines) < orbit_lines + 1:
            raise ValueError(f"record has {len(lines)} lines, a {system.name} record has {orbit_lines + 1}")
        first = lines[0]
        if rinex3:
            prn_text = first[1:3]
            date = (first[4:8], first[9:11], first[12:14], first[15:17], first[18:20], first[21:23])
            clock_start, orbit_start = 23, 4
        else:
            prn_text = first[0:2]
            date = (first[3:5], first[6:8], first[9:11], first[12:14], first[15:17], first[17:22])
            clock_start, orbit_start = 22, 3
        try:
            year = int(date[0]) if rinex3 else timesys.full_year(int(date[0]))
            record = cls(lines, system, int(prn_text), year, int(date[1]), int(date[2]), int(date[3]),
                         int(date[4]), timesys.seconds_text_to_ns(date[5]), clock_start, orbit_start)
            record.calendar_ns()      # an impossible date is a bad epoch line
        except ValueError as err:
            raise ValueError(f"bad satellite/epoch {first[:23]!r}: {err}") from err
        return record

    def calendar_ns(self) -> int:
        """The epoch as ns since 1980-01-06 00:00:00 of the record's own (continuous) time scale."""
        return timesys.calendar_to_ns(self.year, self.month, self.day, self.hour, self.minute, self.sec_ns)

    def value(self, line_index: int, slot: int, name: str, optional: bool = False) -> float:
        """Field ``slot`` (0-3) of orbit line ``line_index`` (0 = the clock fields of the epoch line).

        A missing line reads as blank; blank or unreadable -> ValueError naming the field, or NaN
        when ``optional``.
        """
        if line_index == 0:
            line, start = self.lines[0], self.clock_start
        else:
            line = self.lines[line_index] if line_index < len(self.lines) else ""
            start = self.orbit_start
        text = line[start + slot * _FIELD:start + (slot + 1) * _FIELD]
        try:
            return _number(text)
        except ValueError as err:
            if optional:
                return math.nan
            raise ValueError(f"field {name} (orbit line {line_index}) = {text.strip()!r}: {err}") from err

    def kepler_values(self, fields: tuple[tuple[str, int, int, str, bool], ...]) -> dict[str, float | int]:
        """The fields of a Keplerian record by the table (attribute, line, slot, name, integer)."""
        values: dict[str, float | int] = {}
        for attr, line_index, slot, name, integer in fields:
            v = self.value(line_index, slot, name)
            values[attr] = int(v) if integer else v
        return values


def read_nav_file(source: Source, *, strict: bool = False) -> NavResult:
    """Read a RINEX 2/3 navigation file or byte stream; GPS LNAV records -> :class:`GpsEphemeris`."""
    path = source_name(source)
    stats = ReadStats(path, strict=strict)
    with open_rinex_text(source) as lines:
        header, body, n_lines = parse_header(lines, path)
        if header.file_type not in ("N", "G", "H"):
            raise DataError(f"{path}:1: not a navigation file (RINEX file type {header.file_type!r})")
        if not 2.0 <= header.version < 4.0:
            raise DataError(f"{path}:1: RINEX navigation version {header.version} not supported "
                            "(2.xx and 3.xx are)")
        result = NavResult([], header, stats, klobuchar_alpha=header.klobuchar_alpha,
                           klobuchar_beta=header.klobuchar_beta)
        cursor = LineCursor(body, n_lines)
        _read_records(cursor, result)
    return result


def _read_records(cur: LineCursor, result: NavResult) -> None:
    header = result.header
    stats = result.stats
    rinex3 = header.is_rinex3
    seen: set[Ephemeris] = set()
    line = cur.next()
    while line is not None:
        if not line.strip():
            stats.ignore("blank line")
            line = cur.next()
            continue
        start = cur.line_no
        if not _is_record_start(line, rinex3):
            stats.skip("line outside a navigation record", start, repr(line[:40]))
            line = cur.next()
            continue
        record = [line]
        line = cur.next()
        while line is not None and line.strip() and not _is_record_start(line, rinex3):
            record.append(line)
            line = cur.next()
        letter = record[0][0] if rinex3 else header.system
        if letter == " " and rinex3:
            letter = "G"
        system = _KEPLER_SYSTEMS.get(letter) if (rinex3 or letter in "GR") else None
        name = _SYSTEM_NAMES.get(letter, letter)
        if system is None:
            stats.ignore(f"{name} records")
            result.ignored_by_system[name] = result.ignored_by_system.get(name, 0) + 1
            continue
        eph: Ephemeris | None
        try:
            if system is GnssSystem.GPS:
                eph = _gps_record(record, rinex3)
            elif system is GnssSystem.GLONASS:
                eph = _glonass_record(record, rinex3)
            else:
                eph = _kepler_record(record, rinex3, system)
        except ValueError as err:
            stats.skip(f"unreadable {name} record", start, str(err))
            continue
        if eph is None:
            stats.ignore("GALILEO records of neither I/NAV nor F/NAV")
            result.ignored_by_system["GALILEO other"] = result.ignored_by_system.get("GALILEO other", 0) + 1
            continue
        if eph in seen:
            stats.ignore(f"duplicate {name} records")
            continue
        seen.add(eph)
        if isinstance(eph, GpsEphemeris) and eph.nav_message == "F/NAV":
            result.galileo_fnav.append(eph)
            stats.records_read += 1
            continue
        result.all_ephemerides.append(eph)
        if isinstance(eph, GpsEphemeris) and system is GnssSystem.GPS:
            result.ephemerides.append(eph)
        stats.records_read += 1


def _is_record_start(line: str, rinex3: bool) -> bool:
    if rinex3:
        return line[0:1].isalpha()
    return line[1:2].isdigit() and line[0:1] in (" ", "1", "2", "3")


# Galileo (RINEX 3.04 table A8) and BeiDou (table A14) records share the GPS layout of the orbit;
# they differ in lines 5-7 and in the time scale of the epoch line (GST = GPS time with the GPS
# week; BDT = GPST - 14 s with its own week).
_KEPLER_FIELDS = tuple(f for f in _GPS_FIELDS if f[0] not in ("ura_m", "health", "tgd_s", "iodc"))


def _kepler_record(lines: list[str], rinex3: bool, system: GnssSystem) -> GpsEphemeris | None:
    """A Galileo (I/NAV or F/NAV) or BeiDou record (RINEX 3) -> ephemeris; None for a Galileo record
    of neither I/NAV nor F/NAV."""
    rec = _Record.decode(lines, rinex3, system, _GPS_ORBIT_LINES)
    # the epoch is in the satellite's own time scale: read it as a GPS calendar time to get that
    # scale's week and seconds of week
    toc_week, toc_tow = to_week_tow(rec.calendar_ns())
    nav_message = ""
    if system is GnssSystem.BEIDOU:
        toc_week -= BDT_MINUS_GPS_WEEKS
        health = int(rec.value(6, 1, "SatH1"))
        tgd = rec.value(6, 2, "TGD1 B1/B3")
        aodc = rec.value(7, 1, "AODC", optional=True)
        iodc = int(aodc) if math.isfinite(aodc) else -1
    else:
        sources = int(rec.value(5, 1, "data sources"))
        iodc = -1
        if sources & 0b101:
            health = int(rec.value(6, 1, "SV health")) & _GAL_E1B_HEALTH_BITS
            tgd = rec.value(6, 3, "BGD E5b/E1")
        elif sources & 0b10:
            nav_message = "F/NAV"
            health = (int(rec.value(6, 1, "SV health")) >> 3) & _GAL_E1B_HEALTH_BITS
            tgd = _E1_E5A_RATIO_SQ * rec.value(6, 2, "BGD E5a/E1")
        else:
            return None
    week_field = int(rec.value(5, 2, "week"))
    week = toc_week + ((week_field - toc_week + 512) % 1024) - 512
    tx = rec.value(7, 0, "transmission time", optional=True)
    if not math.isfinite(tx) or abs(tx) >= _UNKNOWN_TX_TIME_S:
        tx = -1.0
    accuracy = rec.value(6, 0, "SV accuracy", optional=True)
    return GpsEphemeris(prn=rec.prn, week=week, toc_s=toc_tow, fit_interval_h=4.0, transmission_tow_s=tx,
                        health=health, tgd_s=tgd, iodc=iodc,
                        ura_m=accuracy if math.isfinite(accuracy) and accuracy > 0 else 2.0,
                        system=system, nav_message=nav_message,
                        **rec.kepler_values(_KEPLER_FIELDS))  # type: ignore[arg-type]


def _gps_record(lines: list[str], rinex3: bool) -> GpsEphemeris:
    """Decode one GPS record; ValueError naming the field that is missing or unreadable."""
    rec = _Record.decode(lines, rinex3, GnssSystem.GPS, _GPS_ORBIT_LINES)
    toc_week, toc_tow = to_week_tow(rec.calendar_ns())     # the time of clock is GPS time
    week_field = int(rec.value(5, 2, "GPS week"))
    week = toc_week + ((week_field - toc_week + 512) % 1024) - 512
    fit = rec.value(7, 1, "fit interval", optional=True)
    if not math.isfinite(fit) or fit == 0.0:
        fit = 4.0
    elif fit == 1.0:
        fit = 6.0
    tx = rec.value(7, 0, "transmission time", optional=True)
    if not math.isfinite(tx) or abs(tx) >= _UNKNOWN_TX_TIME_S:
        tx = -1.0
    return GpsEphemeris(prn=rec.prn, week=week, toc_s=toc_tow, fit_interval_h=fit,
                        transmission_tow_s=tx, **rec.kepler_values(_GPS_FIELDS))  # type: ignore[arg-type]


def _glonass_record(lines: list[str], rinex3: bool) -> GlonassEphemeris:
    """A GLONASS record -> ephemeris; ValueError naming the field that is missing or unreadable."""
    rec = _Record.decode(lines, rinex3, GnssSystem.GLONASS, _GLONASS_ORBIT_LINES)
    # the epoch (tb) is UTC: a UTC calendar time read as continuous, then the leap seconds
    utc_ns = rec.calendar_ns()
    leap = leap_seconds_at(dt.date(rec.year, rec.month, rec.day))
    value = rec.value
    channel = round(value(2, 3, "frequency number"))
    if channel not in _GLONASS_CHANNELS:
        raise ValueError(f"field frequency number (orbit line 2) = {channel}: outside -7..+6")
    toe_gps_ns = utc_ns + leap * NS_PER_S
    # message frame time: seconds of the UTC week (RINEX 3), or of the UTC day (some RINEX 2
    # writers); the instant nearest before the epoch + half a day
    frame_s = value(0, 2, "message frame time")
    period_ns = NS_PER_WEEK if frame_s >= 86_400.0 else 86_400 * NS_PER_S
    frame_ns = (utc_ns // period_ns) * period_ns + round(frame_s * NS_PER_S)
    if frame_ns > utc_ns + period_ns // 2:
        frame_ns -= period_ns
    elif frame_ns < utc_ns - period_ns // 2:
        frame_ns += period_ns
    pos = tuple(_KM * value(i, 0, f"{axis} position") for i, axis in ((1, "X"), (2, "Y"), (3, "Z")))
    vel = tuple(_KM * value(i, 1, f"{axis} velocity") for i, axis in ((1, "X"), (2, "Y"), (3, "Z")))
    acc = tuple(_KM * value(i, 2, f"{axis} acceleration") for i, axis in ((1, "X"), (2, "Y"), (3, "Z")))
    return GlonassEphemeris(
        prn=rec.prn, frequency_channel=channel, toe_gps_ns=toe_gps_ns,
        pos_e_m=pos, vel_e_mps=vel, acc_e_mps2=acc,  # type: ignore[arg-type]
        minus_tau_n_s=value(0, 0, "-TauN"), gamma_n=value(0, 1, "+GammaN"),
        health=int(value(1, 3, "health")), age_days=int(value(3, 3, "age of operation")),
        transmission_gps_ns=frame_ns + leap * NS_PER_S)
