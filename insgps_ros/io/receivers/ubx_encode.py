"""UBX encoder for simulated u-blox receivers, built with pyubx2's ``UBXMessage`` (real frames).

RXM-RAWX from :class:`ObservationEpoch`, RXM-SFRBX (GPS LNAV subframes from
:mod:`insgps_ros.io.receivers.gps_lnav`, with parity, in the u-blox word convention), NAV-PVT from a position
and velocity, NAV-RELPOSNED from a moving-base baseline, TIM-TP for the next PPS edge. Quantization
is the message format's: RAWX C/N0 1 dB-Hz, lock time 1 ms (capped at 64.5 s), Doppler float32,
std-dev indices; NAV-PVT 1e-7 deg and mm; RELPOSNED 0.1 mm and 1e-5 deg.
"""

from __future__ import annotations

import datetime as dt
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from pyubx2 import GET, UBXMessage

from insgps_ros.io.receivers import gps_lnav
from insgps_ros.io.receivers.ubx import CP_STD_UNIT_CYCLES, DO_STD_UNIT_HZ, PR_STD_UNIT_M, RINEX_TO_UBX
from insgps_ros.nav import earth
from insgps_ros.nav.gnss.types import FloatArray, GnssSystem, GpsEphemeris, ObservationEpoch
from insgps_ros.nav.gpstime import DEFAULT_LEAP_SECONDS, GPS_EPOCH_UNIX_S, NS_PER_S, to_week_tow

LOCKTIME_MAX_MS = 64_500


def _std_index(sigma: float, unit: float, log2: bool, top: int = 15) -> int:
    if not math.isfinite(sigma) or sigma <= 0:
        return top
    index = math.ceil(math.log2(sigma / unit)) if log2 else math.ceil(sigma / unit)
    return min(max(index, 0), top)


def rxm_rawx(epoch: ObservationEpoch, leap_seconds: int = DEFAULT_LEAP_SECONDS) -> bytes:
    week, tow = to_week_tow(epoch.gps_ns)
    fields: dict[str, Any] = {"rcvTow": tow, "week": week, "leapS": leap_seconds, "leapSec": 1,
                              "clkReset": 0, "reserved1": 1}          # version 1
    n = 0
    for obs in epoch.observations:
        ids = RINEX_TO_UBX.get((obs.system, obs.signal))
        if ids is None:
            continue
        n += 1
        k = f"{n:02d}"
        sv_id = obs.prn + 100 if obs.system is GnssSystem.SBAS else obs.prn
        pr_ok, cp_ok = math.isfinite(obs.pseudorange_m), math.isfinite(obs.carrier_phase_cycles)
        lock_ms = 0 if obs.cycle_slip else min(round(obs.lock_time_s * 1000.0), LOCKTIME_MAX_MS) \
            if math.isfinite(obs.lock_time_s) else 0
        fields.update({
            f"prMes_{k}": obs.pseudorange_m if pr_ok else 0.0,
            f"cpMes_{k}": obs.carrier_phase_cycles if cp_ok else 0.0,
            f"doMes_{k}": obs.doppler_hz if math.isfinite(obs.doppler_hz) else 0.0,
            f"gnssId_{k}": ids[0], f"svId_{k}": sv_id, f"sigId_{k}": ids[1], f"freqId_{k}": 0,
            f"locktime_{k}": lock_ms,
            f"cno_{k}": min(max(round(obs.cn0_dbhz), 0), 255) if math.isfinite(obs.cn0_dbhz) else 0,
            f"prStd_{k}": _std_index(obs.pseudorange_sigma_m, PR_STD_UNIT_M, True),
            f"cpStd_{k}": _std_index(obs.carrier_phase_sigma_cycles, CP_STD_UNIT_CYCLES, False),
            f"doStd_{k}": _std_index(obs.doppler_sigma_hz, DO_STD_UNIT_HZ, True),
            f"prValid_{k}": int(pr_ok), f"cpValid_{k}": int(cp_ok),
            f"halfCyc_{k}": int(obs.half_cycle_resolved), f"subHalfCyc_{k}": 0,
        })
    fields["numMeas"] = n
    return bytes(UBXMessage("RXM", "RXM-RAWX", GET, **fields).serialize())


def rxm_sfrbx_gps(prn: int, dwords: Sequence[int], channel: int = 0) -> bytes:
    fields: dict[str, Any] = {"gnssId": 0, "svId": prn, "sigId": 0, "freqId": 0, "numWords": len(dwords),
                              "chn": channel, "version": 2}
    fields.update({f"dwrd_{i:02d}": int(w) for i, w in enumerate(dwords, 1)})
    return bytes(UBXMessage("RXM", "RXM-SFRBX", GET, **fields).serialize())


class LnavTransmitter:
    """Subframes 1-3 of each ephemeris as SFRBX frames, with the D29*/D30* chain kept per PRN."""

    def __init__(self) -> None:
        self._chain: dict[int, tuple[int, int]] = {}

    def frames(self, eph: GpsEphemeris, gps_ns: int) -> list[bytes]:
        """The three subframes as if they started at the 6 s boundary at or before ``gps_ns``."""
        _, tow = to_week_tow(gps_ns)
        tow_count = int(tow // 6) + 1            # HOW: start time of the next subframe / 6 s
        out = []
        d29, d30 = self._chain.get(eph.prn, (0, 0))
        for source in gps_lnav.encode_subframes(eph, tow_count):
            words, n29, n30 = gps_lnav.transmit_words(source, d29, d30)
            out.append(rxm_sfrbx_gps(eph.prn, gps_lnav.ublox_dwords(words, d29, d30), eph.prn % 32))
            d29, d30 = n29, n30
        self._chain[eph.prn] = (d29, d30)
        return out


def nav_pvt(gps_ns: int, pos_e: Sequence[float] | FloatArray, vel_e: Sequence[float] | FloatArray,
            num_sv: int,
            h_acc_m: float = 0.0, v_acc_m: float = 0.0, s_acc_mps: float = 0.0, pdop: float = 0.0,
            leap_seconds: int = DEFAULT_LEAP_SECONDS) -> bytes:
    """A 3-D fix at ``pos_e`` (ECEF m) moving with ``vel_e`` (m/s); hMSL = height (no geoid model)."""
    lat, lon, height = earth.ecef_to_geodetic(np.asarray(pos_e, dtype=np.float64))
    vel_l = earth.dcm_e_l(lat, lon).T @ np.asarray(vel_e, dtype=np.float64)
    _, tow = to_week_tow(gps_ns)
    utc_s, ns = divmod(gps_ns - leap_seconds * NS_PER_S, NS_PER_S)
    utc = dt.datetime.fromtimestamp(GPS_EPOCH_UNIX_S + utc_s, tz=dt.UTC)
    speed = math.hypot(vel_l[0], vel_l[1])
    fields = {
        "iTOW": round(tow * 1000.0), "year": utc.year, "month": utc.month, "day": utc.day,
        "hour": utc.hour, "min": utc.minute, "second": utc.second, "validDate": 1, "validTime": 1,
        "fullyResolved": 1, "tAcc": 20, "nano": ns, "fixType": 3, "gnssFixOk": 1, "numSV": num_sv,
        "lon": math.degrees(lon), "lat": math.degrees(lat), "height": round(height * 1000.0),
        "hMSL": round(height * 1000.0), "hAcc": round(h_acc_m * 1000.0), "vAcc": round(v_acc_m * 1000.0),
        "velN": round(vel_l[1] * 1000.0), "velE": round(vel_l[0] * 1000.0), "velD": round(-vel_l[2] * 1000.0),
        "gSpeed": round(speed * 1000.0), "headMot": math.degrees(math.atan2(vel_l[0], vel_l[1])) % 360.0,
        "sAcc": round(s_acc_mps * 1000.0), "headAcc": 180.0, "pDOP": pdop,
    }
    return bytes(UBXMessage("NAV", "NAV-PVT", GET, **fields).serialize())


def nav_relposned(gps_ns: int, heading_rad: float, pitch_rad: float, length_m: float,
                  heading_sigma_rad: float, carrier_fixed: bool = True, station_id: int = 0) -> bytes:
    """Moving-base baseline from the base antenna to the rover antenna (NED, cm + 0.1 mm parts)."""
    north = length_m * math.cos(pitch_rad) * math.cos(heading_rad)
    east = length_m * math.cos(pitch_rad) * math.sin(heading_rad)
    down = -length_m * math.sin(pitch_rad)
    _, tow = to_week_tow(gps_ns)
    sigma_mm = heading_sigma_rad * length_m * 1000.0
    fields: dict[str, Any] = {
        "version": 1, "refStationID": station_id, "iTOW": round(tow * 1000.0),
        "relPosHeading": math.degrees(heading_rad) % 360.0,
        "accN": sigma_mm, "accE": sigma_mm, "accD": sigma_mm, "accLength": 1.0,
        "accHeading": math.degrees(heading_sigma_rad), "gnssFixOK": 1, "diffSoln": 1, "relPosValid": 1,
        "carrSoln": 2 if carrier_fixed else 1, "isMoving": 1, "relPosHeadingValid": 1,
    }
    for name, value_m in (("N", north), ("E", east), ("D", down), ("Length", length_m)):
        tenth_mm = round(value_m * 10_000.0)
        cm = int(tenth_mm / 100)                        # toward zero: the 0.1 mm part keeps the sign
        fields[f"relPos{name}"] = cm
        fields[f"_HPrelPos{name}"] = (tenth_mm - 100 * cm) * 0.01     # pyubx2 scales it in cm
    return bytes(UBXMessage("NAV", "NAV-RELPOSNED", GET, **fields).serialize())


def tim_tp(pulse_gps_ns: int, quantization_error_s: float = 0.0) -> bytes:
    """TIM-TP announcing the GPS time of the next pulse (time base GNSS)."""
    week, tow = to_week_tow(pulse_gps_ns)
    tow_ms = int(tow * 1000.0)
    sub_ms = (pulse_gps_ns - (week * 604_800_000 + tow_ms) * 1_000_000) / 1e6
    fields = {"towMS": tow_ms, "towSubMS": sub_ms, "qErr": round(quantization_error_s * 1e12), "week": week,
              "timeBase": 0, "utc": 1, "raim": 2, "qErrInvalid": 0}
    return bytes(UBXMessage("TIM", "TIM-TP", GET, **fields).serialize())
