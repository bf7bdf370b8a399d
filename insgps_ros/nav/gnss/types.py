"""The project's own GNSS data types, shared by RINEX readers, receiver decoders and the core.

Units are in the field names; a missing observable is ``nan``. Times are GPS ns since the GPS epoch
(:mod:`insgps_ros.nav.gpstime`). Signals use RINEX 3 observation codes without the type letter:
``"1C"`` is GPS L1 C/A, ``"2W"`` L2 P(Y), ``"5Q"`` L5 Q and so on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Protocol

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.gpstime import GPS_MINUS_BDT_S, NS_PER_S, SECONDS_PER_WEEK, from_week_tow

FloatArray = npt.NDArray[np.float64]

SPEED_OF_LIGHT_MPS = 299_792_458.0
GPS_L1_HZ = 1_575.42e6
GPS_L2_HZ = 1_227.60e6
GPS_L5_HZ = 1_176.45e6


class GnssSystem(IntEnum):
    """Constellations; values equal insgps_msgs/SatelliteObservation SYSTEM_* constants."""

    GPS = 1
    SBAS = 2
    GALILEO = 3
    BEIDOU = 4
    QZSS = 5
    GLONASS = 6
    IRNSS = 7

    @property
    def rinex_letter(self) -> str:
        return _RINEX_LETTERS[self]

    @classmethod
    def from_rinex_letter(cls, letter: str) -> GnssSystem:
        for system, sys_letter in _RINEX_LETTERS.items():
            if sys_letter == letter:
                return system
        raise ValueError(f"unknown RINEX system letter {letter!r}")


_RINEX_LETTERS = {
    GnssSystem.GPS: "G", GnssSystem.SBAS: "S", GnssSystem.GALILEO: "E", GnssSystem.BEIDOU: "C",
    GnssSystem.QZSS: "J", GnssSystem.GLONASS: "R", GnssSystem.IRNSS: "I",
}


@dataclass(frozen=True, slots=True)
class SystemSignal:
    """One constellation as the solvers use it: its signal (RINEX code without the type letter)
    and the sigma of its broadcast orbit and clock (m, SPP error budget).

    ``alternatives`` are signals to fall back on, in order, where the receivers do not track
    ``signal`` (config ``signal_beidou: "6I,2I"``: B3I, else B1I). :meth:`choose` picks one
    signal per system and epoch, never a mix: the satellites of a system share a receiver code
    bias only within one signal, which is what lets one clock per system (SPP) or one reference
    satellite per system (double differences) absorb it.
    """

    system: GnssSystem
    signal: str
    broadcast_sigma_m: float = 0.0
    alternatives: tuple[str, ...] = ()

    @property
    def preferences(self) -> tuple[str, ...]:
        return (self.signal, *self.alternatives)

    def choose(self, *epochs: ObservationEpoch) -> str:
        """The first of :attr:`preferences` that every one of ``epochs`` (one receiver, or the
        remote and master of a pair) observes with a pseudorange on some satellite of the
        system; ``signal`` when none does."""
        if not self.alternatives:
            return self.signal
        for signal in self.preferences:
            if all(any(o.system == self.system and o.signal == signal and math.isfinite(o.pseudorange_m)
                       for o in epoch.observations) for epoch in epochs):
                return signal
        return self.signal

    def choose_in(self, *indexes: SignalLookup) -> str:
        """:meth:`choose` on epochs indexed by signal (``double_difference.SignalIndex``)."""
        if not self.alternatives:
            return self.signal
        for signal in self.preferences:
            if all(index.has_pseudorange(self.system, signal) for index in indexes):
                return signal
        return self.signal


class SignalLookup(Protocol):
    def has_pseudorange(self, system: GnssSystem, signal: str) -> bool: ...


def sat_key(system: GnssSystem, prn: int) -> str:
    """The satellite keys of solutions and double differences: RINEX 3 ids, e.g. 'G05', 'E11'
    (memoized: formatting cost 0.7 us and runs ~10^5 times per 300 DGPS epochs; at most a few
    hundred distinct satellites)."""
    key = (system, prn)
    text = _SAT_KEYS.get(key)
    if text is None:
        text = _SAT_KEYS[key] = f"{system.rinex_letter}{prn:02d}"
    return text


_SAT_KEYS: dict[tuple[GnssSystem, int], str] = {}


class ReceiverRole(IntEnum):
    """Values equal insgps_msgs/ObservationEpoch ROLE_* constants."""

    REMOTE = 0
    MASTER = 1
    HEADING = 2


@dataclass(slots=True)
class SignalObservation:
    """One signal of one satellite at one receiver epoch."""

    system: GnssSystem
    prn: int
    signal: str                         # RINEX 3 code without type letter, e.g. "1C"
    pseudorange_m: float = math.nan
    carrier_phase_cycles: float = math.nan
    doppler_hz: float = math.nan        # RINEX sign: positive for an approaching satellite
    cn0_dbhz: float = math.nan
    lock_time_s: float = math.nan
    frequency_hz: float = math.nan
    cycle_slip: bool = False            # loss of lock since the previous epoch (RINEX LLI bit 0)
    half_cycle_resolved: bool = True
    pseudorange_sigma_m: float = math.nan
    carrier_phase_sigma_cycles: float = math.nan
    doppler_sigma_hz: float = math.nan

    @property
    def sat_id(self) -> str:
        """RINEX 3 satellite id, e.g. 'G05' (:func:`sat_key`)."""
        return sat_key(self.system, self.prn)

    def with_pseudorange(self, pseudorange_m: float) -> SignalObservation:
        """A copy with another pseudorange (``dataclasses.replace`` costs ~3 us, this ~1 us: the Hatch
        smoother makes one per smoothed signal; every field listed, tested against ``replace``)."""
        return SignalObservation(self.system, self.prn, self.signal, pseudorange_m, self.carrier_phase_cycles,
                                 self.doppler_hz, self.cn0_dbhz, self.lock_time_s, self.frequency_hz,
                                 self.cycle_slip, self.half_cycle_resolved, self.pseudorange_sigma_m,
                                 self.carrier_phase_sigma_cycles, self.doppler_sigma_hz)


@dataclass(slots=True)
class ObservationEpoch:
    """Everything one receiver measured at one epoch (the receiver's time tag)."""

    gps_ns: int
    observations: list[SignalObservation] = field(default_factory=list)
    receiver_id: str = ""
    role: ReceiverRole = ReceiverRole.REMOTE
    epoch_flag: int = 0                 # RINEX epoch flag, 0 = OK
    receiver_clock_bias_s: float = 0.0  # reported by the receiver, 0 when unknown
    clock_bias_applied: bool = False
    station_position_e_m: FloatArray | None = None

    def signals(self, system: GnssSystem = GnssSystem.GPS,
                signal: str = "1C") -> dict[int, SignalObservation]:
        """The observations of one signal, keyed by PRN."""
        return {o.prn: o for o in self.observations if o.system == system and o.signal == signal}


BDT_MINUS_GPS_WEEKS = 1356          # BDT week 0 began at GPS week 1356 (2006-01-01)


@dataclass(frozen=True, slots=True)
class GpsEphemeris:
    """Keplerian broadcast ephemeris and clock: GPS LNAV (IS-GPS-200 subframes 1-3), and with
    ``system`` set the same element set of Galileo I/NAV (OS SIS ICD 5.1) and BeiDou D1/D2
    (BDS-SIS-ICD 5.2.4).

    ``week``, ``toe_s``, ``toc_s`` and ``transmission_tow_s`` are in the satellite's own time
    scale: GPS time; Galileo System Time (its week number continues the GPS week, as RINEX
    writes it); BeiDou Time (BDT week, BDT = GPST - 14 s). ``tgd_s`` is the group delay of the
    single-frequency signal the solvers use: GPS TGD (L1 C/A), Galileo BGD(E1, E5b) (E1 of
    I/NAV), BeiDou TGD1 (B1I). ``iode`` is GPS IODE, Galileo IODnav, BeiDou AODE; ``iodc`` GPS
    IODC, BeiDou AODC, -1 for Galileo.
    """

    prn: int
    week: int                           # full GPS week of toe (rollover resolved)
    toe_s: float                        # seconds of week
    toc_s: float
    sqrt_a_sqrtm: float
    eccentricity: float
    i0_rad: float
    omega0_rad: float
    omega_rad: float
    m0_rad: float
    delta_n_radps: float
    idot_radps: float
    omega_dot_radps: float
    cuc_rad: float
    cus_rad: float
    crc_m: float
    crs_m: float
    cic_rad: float
    cis_rad: float
    af0_s: float
    af1_sps: float
    af2_sps2: float
    tgd_s: float
    iode: int
    iodc: int
    health: int = 0
    ura_m: float = 2.0
    fit_interval_h: float = 4.0
    transmission_tow_s: float = -1.0    # seconds of week, -1 when unknown
    system: GnssSystem = GnssSystem.GPS
    # "F/NAV" for a Galileo F/NAV set (E5a users: E1/E5a clock, tgd_s the E5a group delay
    # (f_E1/f_E5a)^2 BGD(E1,E5a), health of E5a); "" for every other set
    nav_message: str = ""

    def to_gps_ns(self, week: int, tow_s: float) -> int:
        """A (week, seconds of week) of this satellite's time scale as GPS ns."""
        if self.system is GnssSystem.BEIDOU:
            return from_week_tow(week + BDT_MINUS_GPS_WEEKS, tow_s) + GPS_MINUS_BDT_S * NS_PER_S
        return from_week_tow(week, tow_s)

    @property
    def sat_id(self) -> str:
        return f"{self.system.rinex_letter}{self.prn:02d}"

    @property
    def toe_gps_ns(self) -> int:
        return self.to_gps_ns(self.week, self.toe_s)

    @property
    def toc_gps_ns(self) -> int:
        """Time of clock; toc may fall in the week before/after toe near a rollover."""
        dt = self.toc_s - self.toe_s
        week = self.week - 1 if dt > 302_400 else self.week + 1 if dt < -302_400 else self.week
        return self.to_gps_ns(week, self.toc_s)

    @property
    def beidou_geo(self) -> bool:
        """BeiDou GEO satellites (C01-C05, C59-C63) use their own orbit rotation (BDS-SIS-ICD)."""
        return self.system is GnssSystem.BEIDOU and (self.prn <= 5 or self.prn >= 59)


# a GLONASS set is used up to 30 min from tb (sets come every 30 min; RTKLIB's MAXDTOE_GLO)
GLONASS_FIT_INTERVAL_H = 1.0


@dataclass(frozen=True, slots=True)
class GlonassEphemeris:
    """GLONASS FDMA broadcast ephemeris (ICD GLONASS 2008 edition 5.1, 4.4 and A.3.1.2): the
    satellite's state vector at ``tb`` in PZ-90 (taken as ITRF/WGS-84, < 0.4 m since PZ-90.11),
    the luni-solar acceleration at ``tb`` and the clock.

    ``toe_gps_ns`` is ``tb`` as GPS ns (tb is broadcast in GLONASST = UTC(SU) + 3 h and written in
    UTC by RINEX: :func:`insgps_ros.nav.gpstime.glonasst_to_gps_ns`). Clock: dt^s = -tau_n +
    gamma_n (t - tb) (ICD 3.3.3 eq. for t_b; RINEX writes -tau_n and +gamma_n), relative to
    GLONASS time: the GPS/GLONASS time offset is left to a system clock of the solver.
    ``frequency_channel`` is k of f = 1602 + 0.5625 k MHz (-7..+6). ``iode`` is tb in 15-min
    units within the day (the issue of data RTKLIB uses); ``health`` the Bn MSB (RINEX health).
    """

    prn: int                            # slot number 1-24 (RINEX R01..)
    frequency_channel: int
    toe_gps_ns: int
    pos_e_m: tuple[float, float, float]
    vel_e_mps: tuple[float, float, float]
    acc_e_mps2: tuple[float, float, float]    # luni-solar acceleration at tb
    minus_tau_n_s: float
    gamma_n: float
    health: int = 0
    age_days: int = 0
    transmission_gps_ns: int = -1       # message frame time, -1 when unknown
    ura_m: float = 5.0
    fit_interval_h: float = GLONASS_FIT_INTERVAL_H
    system: GnssSystem = GnssSystem.GLONASS

    @property
    def sat_id(self) -> str:
        return f"R{self.prn:02d}"

    @property
    def toe_s(self) -> float:
        """GPS seconds of week of tb."""
        return (self.toe_gps_ns % (SECONDS_PER_WEEK * NS_PER_S)) / NS_PER_S

    @property
    def toc_gps_ns(self) -> int:
        return self.toe_gps_ns

    @property
    def transmission_tow_s(self) -> float:
        """GPS seconds of week of the message frame time (-1 when unknown)."""
        if self.transmission_gps_ns < 0:
            return -1.0
        return (self.transmission_gps_ns % (SECONDS_PER_WEEK * NS_PER_S)) / NS_PER_S

    @property
    def iode(self) -> int:
        return int((self.toe_gps_ns // NS_PER_S) % 86_400) // 900

    @property
    def beidou_geo(self) -> bool:
        return False


# every broadcast ephemeris the store holds
Ephemeris = GpsEphemeris | GlonassEphemeris


@dataclass(frozen=True, slots=True)
class AntennaHeading:
    """Heading (and pitch) of a dual-antenna / moving-base baseline, local level ENU."""

    gps_ns: int
    heading_rad: float                  # clockwise from North, [0, 2 pi)
    pitch_rad: float = math.nan         # baseline elevation, positive up
    heading_sigma_rad: float = math.nan
    pitch_sigma_rad: float = math.nan
    baseline_length_m: float = math.nan
    baseline_enu_m: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    carrier_fixed: bool = False
    receiver_id: str = ""


@dataclass(frozen=True, slots=True)
class TimePulse:
    """The GPS time of the next 1PPS edge, as a receiver announces it (UBX TIM-TP)."""

    pulse_gps_ns: int
    quantization_error_s: float = 0.0
    utc_based: bool = False


def seconds_between(t1_ns: int, t0_ns: int) -> float:
    """t1 - t0 in float seconds, exact for spans of any length the integers hold."""
    return (t1_ns - t0_ns) / NS_PER_S
