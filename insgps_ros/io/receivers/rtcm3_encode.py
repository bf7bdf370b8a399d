"""RTCM 3 encoder for simulated base stations: MSM4-7 (GPS), 1019, 1005 (RTCM 10403.3).

pyrtcm parses RTCM but builds messages only from a payload, so the bit packing is here, driven by
data tables (field, bits, signed, scale); every message it makes is checked by pyrtcm and by
:mod:`insgps_ros.io.receivers.rtcm3` in the round-trip tests. Out-of-range or missing values get the field's
"invalid" marker as the standard defines it.

MSM carrier phase: the fine phaserange field spans +-1171 m around the rough range, so the
encoder removes an integer number of cycles from the phase when a lock starts (the standard allows
any integer shift as long as the lock time restarts); :class:`MsmEncoder` keeps that shift per
signal while the lock lasts and restarts it (lock time 0) if the code-carrier divergence ever
leaves the field.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from insgps_ros.io.receivers import gps_lnav
from insgps_ros.io.receivers.rtcm3 import RANGE_MS_M, msm_lock_time_s
from insgps_ros.io.receivers.stream import crc24q
from insgps_ros.nav.gnss.types import (
    SPEED_OF_LIGHT_MPS,
    FloatArray,
    GnssSystem,
    GpsEphemeris,
    ObservationEpoch,
)
from insgps_ros.nav.gpstime import to_week_tow

# DF395 signal numbers of GPS signals (RTCM 10403.3 Table 3.5-91)
GPS_MSM_SIGNAL_IDS = {"1C": 2, "1P": 3, "1W": 4, "2C": 8, "2P": 9, "2W": 10, "2S": 15, "2L": 16, "2X": 17,
                      "5I": 22, "5Q": 23, "5X": 24, "1S": 30, "1L": 31, "1X": 32}


class BitWriter:
    def __init__(self) -> None:
        self._value = 0
        self._bits = 0

    def put(self, value: int, bits: int, signed: bool = False) -> None:
        lo, hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)
        if not lo <= value <= hi:
            raise ValueError(f"value {value} does not fit {bits} {'signed' if signed else 'unsigned'} bits")
        self._value = (self._value << bits) | (value & ((1 << bits) - 1))
        self._bits += bits

    def payload(self) -> bytes:
        pad = (-self._bits) % 8
        return (self._value << pad).to_bytes((self._bits + pad) // 8, "big")


def frame(payload: bytes) -> bytes:
    """RTCM 3 transport frame: preamble, 10-bit length, payload, CRC-24Q."""
    if len(payload) > 1023:
        raise ValueError(f"RTCM 3 payload of {len(payload)} bytes exceeds 1023")
    head = bytes((0xD3, len(payload) >> 8, len(payload) & 0xFF)) + payload
    return head + crc24q(head).to_bytes(3, "big")


@dataclass(frozen=True, slots=True)
class Field:
    name: str
    bits: int
    signed: bool = False
    scale_exp: int = 0              # value = raw * 2**scale_exp
    semicircles: bool = False       # value given in radians, field in semicircles


def _raw(f: Field, value: float) -> int:
    if f.semicircles:
        value /= gps_lnav.GPS_PI
    return round(math.ldexp(value, -f.scale_exp))


def pack(fields: Sequence[Field], values: dict[str, float]) -> bytes:
    writer = BitWriter()
    for f in fields:
        writer.put(_raw(f, values[f.name]), f.bits, f.signed)
    return writer.payload()


# 1005 (Table 3.5-4): stationary antenna reference point, no height
MSG_1005 = (Field("DF002", 12), Field("DF003", 12), Field("DF021", 6), Field("DF022", 1), Field("DF023", 1),
            Field("DF024", 1), Field("DF141", 1), Field("DF025", 38, True), Field("DF142", 1),
            Field("DF001", 1), Field("DF026", 38, True), Field("DF364", 2), Field("DF027", 38, True))

# 1019 (Table 3.5-21): GPS ephemeris
MSG_1019 = (
    Field("DF002", 12), Field("DF009", 6), Field("DF076", 10), Field("DF077", 4), Field("DF078", 2),
    Field("DF079", 14, True, -43, True), Field("DF071", 8), Field("DF081", 16, False, 4),
    Field("DF082", 8, True, -55), Field("DF083", 16, True, -43), Field("DF084", 22, True, -31),
    Field("DF085", 10), Field("DF086", 16, True, -5), Field("DF087", 16, True, -43, True),
    Field("DF088", 32, True, -31, True), Field("DF089", 16, True, -29), Field("DF090", 32, False, -33),
    Field("DF091", 16, True, -29), Field("DF092", 32, False, -19), Field("DF093", 16, False, 4),
    Field("DF094", 16, True, -29), Field("DF095", 32, True, -31, True), Field("DF096", 16, True, -29),
    Field("DF097", 32, True, -31, True), Field("DF098", 16, True, -5), Field("DF099", 32, True, -31, True),
    Field("DF100", 24, True, -43, True), Field("DF101", 8, True, -31), Field("DF102", 6), Field("DF103", 1),
    Field("DF137", 1),
)


def encode_1005(station_id: int, position_e_m: Sequence[float] | FloatArray, gps: bool = True) -> bytes:
    x, y, z = (float(v) for v in position_e_m)
    values = {"DF002": 1005, "DF003": station_id, "DF021": 0, "DF022": int(gps), "DF023": 0, "DF024": 0,
              "DF141": 0, "DF025": x / 1e-4, "DF142": 0, "DF001": 0, "DF026": y / 1e-4, "DF364": 0,
              "DF027": z / 1e-4}
    return frame(pack(MSG_1005, values))


def encode_1019(eph: GpsEphemeris) -> bytes:
    ura_index = next((i for i, v in enumerate(gps_lnav.URA_M[:-1]) if eph.ura_m <= v), 15)
    values = {
        "DF002": 1019, "DF009": eph.prn, "DF076": eph.week % 1024, "DF077": ura_index, "DF078": 0,
        "DF079": eph.idot_radps, "DF071": eph.iode, "DF081": eph.toc_s, "DF082": eph.af2_sps2,
        "DF083": eph.af1_sps, "DF084": eph.af0_s, "DF085": eph.iodc, "DF086": eph.crs_m,
        "DF087": eph.delta_n_radps, "DF088": eph.m0_rad, "DF089": eph.cuc_rad, "DF090": eph.eccentricity,
        "DF091": eph.cus_rad, "DF092": eph.sqrt_a_sqrtm, "DF093": eph.toe_s, "DF094": eph.cic_rad,
        "DF095": eph.omega0_rad, "DF096": eph.cis_rad, "DF097": eph.i0_rad, "DF098": eph.crc_m,
        "DF099": eph.omega_rad, "DF100": eph.omega_dot_radps, "DF101": eph.tgd_s, "DF102": eph.health,
        "DF103": 0, "DF137": 0 if eph.fit_interval_h <= 4.0 else 1,
    }
    return frame(pack(MSG_1019, values))


# MSM fine-field resolutions (ms for ranges, m/s for rates) and invalid markers, by MSM type
# (code bits, code resolution 2^x ms, phase bits, phase resolution): DF400/DF401 (MSM4/5),
# DF405/DF406 (MSM6/7)
_FINE = {4: (15, -24, 22, -29), 5: (15, -24, 22, -29), 6: (20, -29, 24, -31), 7: (20, -29, 24, -31)}
_LOCK_TABLE_DF407 = [msm_lock_time_s(i, True) for i in range(705)]


def lock_indicator(lock_s: float, extended: bool) -> int:
    """Largest lock-time indicator whose minimum lock time does not exceed ``lock_s``."""
    if not math.isfinite(lock_s) or lock_s <= 0:
        return 0
    if not extended:
        ms = lock_s * 1000.0
        return 0 if ms < 32 else min(int(math.log2(ms)) - 4, 15)
    lo, hi = 0, 704
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if _LOCK_TABLE_DF407[mid] <= lock_s + 1e-12:
            lo = mid
        else:
            hi = mid - 1
    return lo


class MsmEncoder:
    """GPS MSM4/5/6/7 from observation epochs; keeps the per-lock integer phase shifts."""

    def __init__(self, msm: int = 7, station_id: int = 0) -> None:
        if msm not in _FINE:
            raise ValueError(f"MSM type must be 4..7, got {msm}")
        self.msm = msm
        self.station_id = station_id
        self.phase_shift_cycles: dict[tuple[int, str], int] = {}

    def encode(self, epoch: ObservationEpoch, more: bool = False) -> bytes:
        gps = [o for o in epoch.observations if o.system is GnssSystem.GPS and o.signal in GPS_MSM_SIGNAL_IDS]
        prns = sorted({o.prn for o in gps})
        signals = sorted({o.signal for o in gps}, key=lambda s: GPS_MSM_SIGNAL_IDS[s])
        cells = {(o.prn, o.signal): o for o in gps}
        kind = self.msm
        code_bits, code_exp, phase_bits, phase_exp = _FINE[kind]
        extended = kind in (6, 7)
        with_rate = kind in (5, 7)
        _, tow = to_week_tow(epoch.gps_ns)
        tow_ms = round(tow * 1000.0)

        rough_ms: dict[int, float] = {}
        rough_rate: dict[int, int] = {}
        for prn in prns:
            first = next(cells[(prn, s)] for s in signals if (prn, s) in cells)
            pr_ms = first.pseudorange_m / RANGE_MS_M
            rough_ms[prn] = round(pr_ms * 1024) / 1024 if math.isfinite(pr_ms) else math.nan
            lam = SPEED_OF_LIGHT_MPS / first.frequency_hz
            rate = -first.doppler_hz * lam
            rough_rate[prn] = round(rate) if math.isfinite(rate) else -8192

        w = BitWriter()
        w.put(1070 + kind, 12)
        w.put(self.station_id, 12)
        w.put(tow_ms, 30)
        w.put(int(more), 1)
        for bits in (3, 7, 2, 2, 1, 3):          # IODS, reserved, clock steering, ext clock, smoothing
            w.put(0, bits)
        sat_mask = sum(1 << (64 - prn) for prn in prns)
        sig_mask = sum(1 << (32 - GPS_MSM_SIGNAL_IDS[s]) for s in signals)
        w.put(sat_mask, 64)
        w.put(sig_mask, 32)
        order = [(prn, s) for prn in prns for s in signals]
        for key in order:
            w.put(int(key in cells), 1)
        present = [key for key in order if key in cells]

        for prn in prns:
            w.put(int(rough_ms[prn]) if math.isfinite(rough_ms[prn]) else 255, 8)
        if with_rate:
            for _ in prns:
                w.put(0, 4)                        # extended satellite info: none for GPS
        for prn in prns:
            fraction = rough_ms[prn] - int(rough_ms[prn]) if math.isfinite(rough_ms[prn]) else 0.0
            w.put(round(fraction * 1024) % 1024, 10)
        if with_rate:
            for prn in prns:
                w.put(rough_rate[prn], 14, True)

        fine_code, fine_phase, locks, half, cnr, fine_rate = [], [], [], [], [], []
        for prn, sig in present:
            obs = cells[(prn, sig)]
            lam = SPEED_OF_LIGHT_MPS / obs.frequency_hz
            rough = rough_ms[prn]
            code = obs.pseudorange_m / RANGE_MS_M - rough
            code_raw = round(math.ldexp(code, -code_exp)) if math.isfinite(code) else None
            limit = 1 << (code_bits - 1)
            fine_code.append(code_raw if code_raw is not None and -limit < code_raw < limit else -limit)
            lock_s = obs.lock_time_s
            phase_raw = -(1 << (phase_bits - 1))
            if math.isfinite(obs.carrier_phase_cycles) and math.isfinite(rough):
                key = (prn, sig)
                if obs.cycle_slip or key not in self.phase_shift_cycles:
                    self.phase_shift_cycles[key] = round(obs.carrier_phase_cycles - obs.pseudorange_m / lam)
                phase = ((obs.carrier_phase_cycles - self.phase_shift_cycles[key]) * lam / RANGE_MS_M
                         - rough)
                raw = round(math.ldexp(phase, -phase_exp))
                if not -(1 << (phase_bits - 1)) < raw < (1 << (phase_bits - 1)):
                    # code-carrier divergence left the field: new shift, lock restarts
                    self.phase_shift_cycles[key] = round(obs.carrier_phase_cycles - obs.pseudorange_m / lam)
                    phase = ((obs.carrier_phase_cycles - self.phase_shift_cycles[key]) * lam / RANGE_MS_M
                             - rough)
                    raw = round(math.ldexp(phase, -phase_exp))
                    lock_s = 0.0
                phase_raw = raw
            fine_phase.append(phase_raw)
            locks.append(lock_indicator(0.0 if obs.cycle_slip else lock_s, extended))
            half.append(0 if obs.half_cycle_resolved else 1)
            cn0 = obs.cn0_dbhz if math.isfinite(obs.cn0_dbhz) else 0.0
            cnr.append(min(max(round(cn0 * 16), 0), 1023) if extended else min(max(round(cn0), 0), 63))
            rate = -obs.doppler_hz * lam - rough_rate[prn]
            rate_raw = round(rate / 1e-4) if math.isfinite(rate) else -16384
            fine_rate.append(rate_raw if -16384 < rate_raw < 16384 else -16384)
        for value in fine_code:
            w.put(value, code_bits, True)
        for value in fine_phase:
            w.put(value, phase_bits, True)
        for value in locks:
            w.put(value, 10 if extended else 4)
        for value in half:
            w.put(value, 1)
        for value in cnr:
            w.put(value, 10 if extended else 6)
        if with_rate:
            for value in fine_rate:
                w.put(value, 15, True)
        return frame(w.payload())

