"""RINEX 3.04 writers: observation files from :class:`ObservationEpoch`, GPS navigation files.

Layout per the RINEX 3.04 specification (IGS/RTCM, 2018): header labels in columns 61-80;
observation records ``> yyyy mm dd hh mm ss.sssssss  f nnn`` and one line per satellite with
F14.3 + LLI + SSI per observable; navigation records with D19.12 fields (written with ``E``).

Observation types per system are those that carry data: C (pseudorange, m), L (carrier, cycles),
D (Doppler, Hz), S (C/N0, dB-Hz) for each signal code seen. LLI bit 0 is a loss of lock since the
previous epoch (``cycle_slip``), bit 1 a half-cycle ambiguity (``half_cycle_resolved`` False). SSI
is the RINEX 3 mapping of C/N0 (1 below 12 dB-Hz ... 9 at 54 dB-Hz and above). Values that do not
fit F14.3 are left blank and counted. No phase shift corrections are applied (SYS / PHASE SHIFT
says 0.0 for every phase type); epochs are in receiver time (GPS), the clock offset is not written.
"""

from __future__ import annotations

import datetime as dt
import itertools
import logging
import math
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from insgps_ros.io.atomic import atomic_output
from insgps_ros.io.errors import DataError
from insgps_ros.nav.gnss import signals
from insgps_ros.nav.gnss.types import GnssSystem, GpsEphemeris, ObservationEpoch, SignalObservation
from insgps_ros.nav.gpstime import GPS_EPOCH_UNIX_S, NS_PER_S

log = logging.getLogger(__name__)

RINEX_VERSION = "3.04"
_KINDS = ("C", "L", "D", "S")
_SYSTEM_ORDER = (GnssSystem.GPS, GnssSystem.GLONASS, GnssSystem.GALILEO, GnssSystem.BEIDOU,
                 GnssSystem.QZSS, GnssSystem.SBAS, GnssSystem.IRNSS)
_F14_MAX = 9_999_999_999.999


@dataclass
class ObsHeaderInfo:
    """What the header says about the site and the equipment (CLI options)."""

    marker_name: str = "UNKNOWN"
    marker_type: str = "NON_GEODETIC"
    observer: str = ""
    agency: str = ""
    receiver_number: str = ""
    receiver_type: str = ""
    receiver_version: str = ""
    antenna_number: str = ""
    antenna_type: str = ""
    approx_position_e_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    antenna_delta_hen_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    program: str = "insgps convert"
    run_by: str = ""
    leap_seconds: int | None = None
    comments: Sequence[str] = ()


@dataclass
class WriteReport:
    epochs: int = 0
    satellites: int = 0
    observations: int = 0
    skipped: Counter[str] = field(default_factory=Counter)


def _line(content: str, label: str) -> str:
    return f"{content:<60.60}{label:<20}\n"


def _gps_calendar(gps_ns: int) -> tuple[int, int, int, int, int, float]:
    seconds, ns = divmod(int(gps_ns), NS_PER_S)
    t = dt.datetime.fromtimestamp(GPS_EPOCH_UNIX_S + seconds, tz=dt.UTC)   # GPS time, no leap seconds
    return t.year, t.month, t.day, t.hour, t.minute, t.second + ns / NS_PER_S


def _obs_code(obs: SignalObservation, kind: str) -> str:
    return f"{kind}{obs.signal}"


def _value(obs: SignalObservation, kind: str) -> float:
    if kind == "C":
        return obs.pseudorange_m
    if kind == "L":
        return obs.carrier_phase_cycles
    if kind == "D":
        return obs.doppler_hz
    return obs.cn0_dbhz


def ssi_from_cn0(cn0_dbhz: float) -> int:
    """RINEX 3 signal strength indicator (section 5.7), 0 when unknown."""
    if not math.isfinite(cn0_dbhz):
        return 0
    return min(max(int(cn0_dbhz // 6), 1), 9)


def observation_types(epochs: Iterable[ObservationEpoch]) -> dict[GnssSystem, list[str]]:
    """Per system, the observation codes that carry at least one value, in RINEX order."""
    seen: dict[GnssSystem, set[str]] = {}
    for epoch in epochs:
        for obs in epoch.observations:
            for kind in _KINDS:
                if math.isfinite(_value(obs, kind)):
                    seen.setdefault(obs.system, set()).add(_obs_code(obs, kind))
    return {system: sorted(seen[system], key=lambda c: (c[1], c[2], _KINDS.index(c[0])))
            for system in _SYSTEM_ORDER if system in seen}


def write_obs(out: Path | TextIO, epochs: Sequence[ObservationEpoch], info: ObsHeaderInfo,
              systems: Iterable[GnssSystem] | None = None) -> WriteReport:
    """Write a RINEX 3.04 observation file; ``systems`` restricts the constellations written."""
    wanted = set(systems) if systems is not None else None
    kept = [ObservationEpoch(e.gps_ns, [o for o in e.observations if wanted is None or o.system in wanted],
                             e.receiver_id, e.role, e.epoch_flag) for e in epochs]
    kept = [e for e in kept if e.observations]
    if not kept:
        raise DataError(f"{_name(out)}: no observations to write")
    types = observation_types(kept)
    report = WriteReport()
    _write_to(out, "observation", lambda fh: _write_obs(fh, kept, info, types, report))
    return report


def _name(out: Path | TextIO) -> str:
    return str(out) if isinstance(out, Path) else getattr(out, "name", "<stream>")


def _write_to(out: Path | TextIO, kind: str, write: Callable[[TextIO], None]) -> None:
    """Run ``write`` on an open stream, or on ``out`` opened as ASCII with LF line ends."""
    if not isinstance(out, Path):
        write(out)
        return
    try:
        with atomic_output(out) as fh:        # complete or absent: a failed write leaves nothing
            write(fh)
    except DataError as err:
        raise DataError(f"cannot write RINEX {kind} file: {err}") from err


def _write_obs(fh: TextIO, epochs: list[ObservationEpoch], info: ObsHeaderInfo,
               types: dict[GnssSystem, list[str]], report: WriteReport) -> None:
    single = len(types) == 1
    system_letter = next(iter(types)).rinex_letter if single else "M"
    now = dt.datetime.now(dt.UTC).strftime("%Y%m%d %H%M%S UTC")
    fh.write(_line(f"{RINEX_VERSION:>9}{'':11}{'OBSERVATION DATA':<20}{system_letter}",
                   "RINEX VERSION / TYPE"))
    fh.write(_line(f"{info.program:<20.20}{info.run_by:<20.20}{now:<20}", "PGM / RUN BY / DATE"))
    for comment in info.comments:
        fh.write(_line(comment, "COMMENT"))
    fh.write(_line(info.marker_name, "MARKER NAME"))
    fh.write(_line(info.marker_type, "MARKER TYPE"))
    fh.write(_line(f"{info.observer:<20.20}{info.agency:<40.40}", "OBSERVER / AGENCY"))
    fh.write(_line(f"{info.receiver_number:<20.20}{info.receiver_type:<20.20}{info.receiver_version:<20.20}",
                   "REC # / TYPE / VERS"))
    fh.write(_line(f"{info.antenna_number:<20.20}{info.antenna_type:<20.20}", "ANT # / TYPE"))
    fh.write(_line("".join(f"{v:14.4f}" for v in info.approx_position_e_m), "APPROX POSITION XYZ"))
    fh.write(_line("".join(f"{v:14.4f}" for v in info.antenna_delta_hen_m), "ANTENNA: DELTA H/E/N"))
    for system, codes in types.items():
        for start in range(0, len(codes), 13):
            head = f"{system.rinex_letter}  {len(codes):3d}" if start == 0 else " " * 6
            fh.write(_line(head + "".join(f" {c}" for c in codes[start:start + 13]), "SYS / # / OBS TYPES"))
    fh.write(_line("DBHZ", "SIGNAL STRENGTH UNIT"))
    interval = _interval_s(epochs)
    if interval is not None:
        fh.write(_line(f"{interval:10.3f}", "INTERVAL"))
    for label, epoch in (("TIME OF FIRST OBS", epochs[0]), ("TIME OF LAST OBS", epochs[-1])):
        y, mo, d, h, mi, s = _gps_calendar(epoch.gps_ns)
        fh.write(_line(f"{y:6d}{mo:6d}{d:6d}{h:6d}{mi:6d}{s:13.7f}     GPS", label))
    for system, codes in types.items():
        for code in codes:
            if code.startswith("L"):
                fh.write(_line(f"{system.rinex_letter} {code} {0.0:8.5f}", "SYS / PHASE SHIFT"))
    if GnssSystem.GLONASS in types:
        slots = _glonass_slots(epochs)
        items = [f" R{prn:02d} {k:2d}" for prn, k in sorted(slots.items())]
        for start in range(0, max(len(items), 1), 8):
            head = f"{len(items):3d} " if start == 0 else "    "
            fh.write(_line(head + "".join(items[start:start + 8]), "GLONASS SLOT / FRQ #"))
        fh.write(_line(" C1C    0.000 C1P    0.000 C2C    0.000 C2P    0.000", "GLONASS COD/PHS/BIS"))
    if info.leap_seconds is not None:
        fh.write(_line(f"{info.leap_seconds:6d}", "LEAP SECONDS"))
    fh.write(_line("", "END OF HEADER"))
    satellites: set[str] = set()
    for epoch in epochs:
        by_sat: dict[str, dict[str, SignalObservation]] = {}
        for obs in epoch.observations:
            by_sat.setdefault(obs.sat_id, {})[obs.signal] = obs
        ordered = sorted(by_sat, key=lambda sat: (_SYSTEM_ORDER.index(GnssSystem.from_rinex_letter(sat[0])),
                                                  int(sat[1:])))
        y, mo, d, h, mi, s = _gps_calendar(epoch.gps_ns)
        fh.write(f"> {y:4d} {mo:02d} {d:02d} {h:02d} {mi:02d}{s:11.7f}  "
                 f"{epoch.epoch_flag:1d}{len(ordered):3d}\n")
        for sat in ordered:
            codes = types[GnssSystem.from_rinex_letter(sat[0])]
            fields = []
            for code in codes:
                cell = by_sat[sat].get(code[1:])
                value = _value(cell, code[0]) if cell is not None else math.nan
                if not math.isfinite(value):
                    fields.append(" " * 16)
                    continue
                if abs(value) > _F14_MAX:
                    report.skipped[f"{code} does not fit F14.3"] += 1
                    fields.append(" " * 16)
                    continue
                lli = 0
                assert cell is not None             # value is finite only for a present cell
                if code[0] == "L":
                    lli = (1 if cell.cycle_slip else 0) | (0 if cell.half_cycle_resolved else 2)
                fields.append(f"{value:14.3f}{lli if lli else ' '}{ssi_from_cn0(cell.cn0_dbhz) or ' '}")
                report.observations += 1
            fh.write((sat + "".join(fields)).rstrip() + "\n")
            satellites.add(sat)
        report.epochs += 1
    report.satellites = len(satellites)


def _glonass_slots(epochs: list[ObservationEpoch]) -> dict[int, int]:
    """GLONASS slot -> frequency channel k, from the FDMA carriers seen."""
    slots: dict[int, int] = {}
    for epoch in epochs:
        for obs in epoch.observations:
            if obs.system is GnssSystem.GLONASS:
                k = signals.glonass_channel(obs.signal, obs.frequency_hz)
                if k is not None:
                    slots[obs.prn] = k
    return slots


def _interval_s(epochs: list[ObservationEpoch]) -> float | None:
    steps = Counter(round((b.gps_ns - a.gps_ns) / 1e6) for a, b in itertools.pairwise(epochs))
    if not steps:
        return None
    return steps.most_common(1)[0][0] / 1000.0


# --------------------------------------------------------------------------------------- navigation
def _d19(value: float) -> str:
    return f"{value:19.12E}"


def write_gps_nav(out: Path | TextIO, ephemerides: Sequence[GpsEphemeris], program: str = "insgps convert",
                  leap_seconds: int | None = None,
                  klobuchar: tuple[Sequence[float], Sequence[float]] | None = None) -> int:
    """Write a RINEX 3.04 GPS navigation file; returns the number of records."""
    if not ephemerides:
        raise DataError(f"{_name(out)}: no GPS ephemerides to write")
    ordered = sorted(ephemerides, key=lambda e: (e.toc_gps_ns, e.prn))
    _write_to(out, "navigation", lambda fh: _write_nav(fh, ordered, program, leap_seconds, klobuchar))
    return len(ordered)


def _write_nav(fh: TextIO, ephemerides: list[GpsEphemeris], program: str, leap_seconds: int | None,
               klobuchar: tuple[Sequence[float], Sequence[float]] | None) -> None:
    now = dt.datetime.now(dt.UTC).strftime("%Y%m%d %H%M%S UTC")
    fh.write(_line(f"{RINEX_VERSION:>9}{'':11}{'N: GNSS NAV DATA':<20}{'G: GPS':<20}",
                   "RINEX VERSION / TYPE"))
    fh.write(_line(f"{program:<20.20}{'':20}{now:<20}", "PGM / RUN BY / DATE"))
    if klobuchar is not None:
        alpha, beta = klobuchar
        fh.write(_line("GPSA " + "".join(f"{v:12.4E}" for v in alpha), "IONOSPHERIC CORR"))
        fh.write(_line("GPSB " + "".join(f"{v:12.4E}" for v in beta), "IONOSPHERIC CORR"))
    if leap_seconds is not None:
        fh.write(_line(f"{leap_seconds:6d}", "LEAP SECONDS"))
    fh.write(_line("", "END OF HEADER"))
    for e in ephemerides:
        y, mo, d, h, mi, s = _gps_calendar(e.toc_gps_ns)
        transmission = e.transmission_tow_s if e.transmission_tow_s >= 0 else 0.999999999e9
        # RINEX week goes with toe (continuous, not mod 1024)
        orbit = [
            (e.iode, e.crs_m, e.delta_n_radps, e.m0_rad),
            (e.cuc_rad, e.eccentricity, e.cus_rad, e.sqrt_a_sqrtm),
            (e.toe_s, e.cic_rad, e.omega0_rad, e.cis_rad),
            (e.i0_rad, e.crc_m, e.omega_rad, e.omega_dot_radps),
            (e.idot_radps, 0.0, e.week, 0.0),           # codes on L2, L2 P flag: not carried
            (e.ura_m, e.health, e.tgd_s, e.iodc),
            (transmission, e.fit_interval_h, 0.0, 0.0),
        ]
        fh.write(f"G{e.prn:02d} {y:4d} {mo:02d} {d:02d} {h:02d} {mi:02d} {round(s):02d}"
                 f"{_d19(e.af0_s)}{_d19(e.af1_sps)}{_d19(e.af2_sps2)}\n")
        for row in orbit:
            fh.write("    " + "".join(_d19(float(v)) for v in row) + "\n")

