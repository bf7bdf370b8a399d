"""u-blox UBX messages (parsed by pyubx2) -> the project's GNSS types.

- RXM-RAWX -> :class:`ObservationEpoch` (per-signal pseudorange m, carrier cycles, Doppler Hz with
  the RINEX sign (u-blox already reports positive for an approaching satellite), C/N0, lock time,
  sigmas from the std-dev indices, cycle slips from the lock time and the half-cycle flag).
- RXM-SFRBX (GPS L1 C/A LNAV) -> parity-checked subframes -> :class:`GpsEphemeris`
  (:mod:`insgps_ros.io.receivers.gps_lnav`); Galileo E1-B I/NAV (:mod:`gal_inav`) and BeiDou D1
  of MEO/IGSO satellites on B1I or B3I (:mod:`bds_d1`) likewise; other navigation messages are
  counted, not decoded.
- NAV-PVT -> :class:`ReceiverFix`; NAV-RELPOSNED -> :class:`AntennaHeading` (moving-base baseline,
  heading clockwise from North); TIM-TP -> :class:`TimePulse`.
- Legacy RXM-RAW (L1 C/A only) and RXM-SFRB (24-bit words, parity stripped by the receiver) of the
  LEA-4T era: the same outputs.

Field units follow the u-blox interface descriptions (ZED-F9P 27.31, LEA-4T protocol 5.x), as
scaled by pyubx2: NAV-PVT height/accuracies in mm, NAV-RELPOSNED relPos* in cm (high-precision
part merged by pyubx2), acc* in mm, headings in degrees.

Time: RAWX carries its full week; messages with only a time of week (RELPOSNED) take the week of the
last time-carrying message, else the reference time the caller gives (``reference_gps_ns``; the
system clock is a fine reference for a live receiver, and a file's own messages for a log).
"""

from __future__ import annotations

import datetime as dt
import logging
import math
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any

from insgps_ros.io.receivers import bds_d1, bds_d2, gal_inav, gps_lnav
from insgps_ros.io.receivers.types import FixType, IonoUtcParameters, ReceiverFix
from insgps_ros.nav.gnss import signals
from insgps_ros.nav.gnss.types import (
    GPS_L1_HZ,
    AntennaHeading,
    GnssSystem,
    GpsEphemeris,
    ObservationEpoch,
    ReceiverRole,
    SignalObservation,
    TimePulse,
)
from insgps_ros.nav.gpstime import (
    DEFAULT_LEAP_SECONDS,
    NS_PER_S,
    from_unix_ns,
    from_week_tow,
    resolve_week,
)

log = logging.getLogger(__name__)

Record = ObservationEpoch | GpsEphemeris | ReceiverFix | AntennaHeading | TimePulse | IonoUtcParameters

# u-blox gnssId -> system; (gnssId, sigId) -> RINEX 3 code (carrier from
# insgps_ros.nav.gnss.signals; GLONASS FDMA from the channel freqId - 7). From the F9 interface
# description, "Signal identifiers" table.
UBX_SYSTEMS = {0: GnssSystem.GPS, 1: GnssSystem.SBAS, 2: GnssSystem.GALILEO, 3: GnssSystem.BEIDOU,
               5: GnssSystem.QZSS, 6: GnssSystem.GLONASS, 7: GnssSystem.IRNSS}
UBX_SIGNALS: dict[tuple[int, int], str] = {
    (0, 0): "1C", (0, 3): "2L", (0, 4): "2S", (0, 6): "5I", (0, 7): "5Q",
    (1, 0): "1C",
    (2, 0): "1C", (2, 1): "1B", (2, 3): "5I", (2, 4): "5Q", (2, 5): "7I", (2, 6): "7Q",
    (2, 8): "6B", (2, 9): "6C", (2, 10): "6A",
    (3, 0): "2I", (3, 1): "2I", (3, 2): "7I", (3, 3): "7I", (3, 4): "6I", (3, 10): "6I",
    (3, 5): "1P", (3, 6): "1D", (3, 7): "5P", (3, 8): "5D",
    (5, 0): "1C", (5, 1): "1Z", (5, 4): "2S", (5, 5): "2L", (5, 8): "5I", (5, 9): "5Q",
    (6, 0): "1C", (6, 2): "2C",
    (7, 0): "5A",
}
# RXM-SFRBX sigIds of BeiDou navigation pages decoded: B1I D1 0, B1I D2 1, B3I D1 4, B3I D2 10
_BDS_NAV_SIGNALS = (0, 1, 4, 10)
_BDS_D2_SIGNALS = (1, 10)
RINEX_TO_UBX = {(UBX_SYSTEMS[g], code): (g, s) for (g, s), code in UBX_SIGNALS.items()
                if (g, s) not in ((3, 1), (3, 3), (3, 10))}

# RXM-RAWX standard deviation encodings (interface description): pr 0.01 m * 2^n, cp 0.004 cycles * n,
# Doppler 0.002 Hz * 2^n.
PR_STD_UNIT_M = 0.01
CP_STD_UNIT_CYCLES = 0.004
DO_STD_UNIT_HZ = 0.002


def ubx_prn(gnss_id: int, sv_id: int) -> int:
    """RINEX PRN of a u-blox svId: SBAS 120..158 -> 20..58, QZSS 193.. (M8 numbering) -> 1.."""
    if gnss_id == 1 and sv_id >= 100:
        return sv_id - 100
    if gnss_id == 5 and sv_id >= 193:
        return sv_id - 192
    return sv_id


def _field(message: Any, name: str, index: int) -> Any:
    return getattr(message, f"{name}_{index:02d}")


def _dwords(message: Any, count: int) -> list[int]:
    out = []
    for i in range(1, count + 1):
        value = _field(message, "dwrd", i)
        out.append(int.from_bytes(value, "little") if isinstance(value, bytes) else int(value))
    return out


@dataclass
class _LockState:
    lock_ms: float
    half_cycle_valid: bool


class UbxDecoder:
    """Stateful mapping of one receiver's UBX messages; :meth:`decode` returns 0..n records.

    State: the last receiver time (week for time-of-week-only messages and for the 10-bit LNAV week),
    lock times per signal (cycle slips), the LNAV assembler. ``skipped`` tallies what was not usable.
    """

    def __init__(self, role: ReceiverRole = ReceiverRole.REMOTE, receiver_id: str = "",
                 reference_gps_ns: int | None = None, leap_seconds: int = DEFAULT_LEAP_SECONDS) -> None:
        self.role = role
        self.receiver_id = receiver_id
        self.reference_gps_ns = (reference_gps_ns if reference_gps_ns is not None
                                 else from_unix_ns(time.time_ns(), leap_seconds))
        self.leap_seconds = leap_seconds
        self.decoded: Counter[str] = Counter()    # messages mapped, by identity
        self.skipped: Counter[str] = Counter()    # what was not usable, by reason
        self._last_time_ns: int | None = None
        self._locks: dict[tuple[int, int, str], _LockState] = {}
        self._legacy_locks: dict[int, bool] = {}
        self._lnav = gps_lnav.LnavAssembler()
        self._inav = gal_inav.InavAssembler()
        self._d1 = bds_d1.D1Assembler()
        self._d2 = bds_d2.D2Assembler()

    @property
    def time_reference_ns(self) -> int:
        """Best known time: the receiver's last epoch, else the caller's reference."""
        return self._last_time_ns if self._last_time_ns is not None else self.reference_gps_ns

    def decode(self, message: Any) -> list[Record]:
        handler = _HANDLERS.get(getattr(message, "identity", ""))
        if handler is None:
            return []
        try:
            records = handler(self, message)
        except (AttributeError, KeyError, TypeError, ValueError, IndexError) as err:
            # a message pyubx2 parsed with fields we cannot use (e.g. an older version): count it
            self.skipped[f"{message.identity}_unusable"] += 1
            log.debug("%s: %s not mapped: %s", self.receiver_id or "ubx", message.identity, err)
            return []
        self.decoded[message.identity] += 1
        return records

    # ----------------------------------------------------------------- RXM-RAWX
    def _rawx(self, msg: Any) -> list[Record]:
        gps_ns = from_week_tow(int(msg.week), float(msg.rcvTow))
        self._last_time_ns = gps_ns
        if getattr(msg, "leapSec", 0):
            self.leap_seconds = int(msg.leapS)
        clock_reset = bool(getattr(msg, "clkReset", 0))
        observations = []
        for i in range(1, int(msg.numMeas) + 1):
            obs = self._rawx_signal(msg, i, clock_reset)
            if obs is not None:
                observations.append(obs)
        return [ObservationEpoch(gps_ns=gps_ns, observations=observations, receiver_id=self.receiver_id,
                                 role=self.role)]

    def _rawx_signal(self, msg: Any, i: int, clock_reset: bool) -> SignalObservation | None:
        gnss_id = int(_field(msg, "gnssId", i))
        sig_id = int(_field(msg, "sigId", i))
        sv_id = int(_field(msg, "svId", i))
        system = UBX_SYSTEMS.get(gnss_id)
        signal = UBX_SIGNALS.get((gnss_id, sig_id))
        if system is None or signal is None:
            self.skipped["rawx_unknown_signal"] += 1
            return None
        if system is GnssSystem.GLONASS and not 1 <= sv_id <= 32:
            self.skipped["rawx_glonass_unknown_slot"] += 1
            return None
        code = signal
        frequency = signals.carrier_frequency_hz(system, code, int(_field(msg, "freqId", i)) - 7)
        prn = ubx_prn(gnss_id, sv_id)
        pr_valid = bool(_field(msg, "prValid", i))
        cp_valid = bool(_field(msg, "cpValid", i))
        half_valid = bool(_field(msg, "halfCyc", i))
        lock_ms = float(_field(msg, "locktime", i))
        key = (gnss_id, prn, code)
        previous = self._locks.get(key)
        slip = (clock_reset or lock_ms == 0 or previous is None or lock_ms < previous.lock_ms
                or previous.half_cycle_valid != half_valid)
        self._locks[key] = _LockState(lock_ms, half_valid)
        return SignalObservation(
            system=system, prn=prn, signal=code,
            pseudorange_m=float(_field(msg, "prMes", i)) if pr_valid else math.nan,
            carrier_phase_cycles=float(_field(msg, "cpMes", i)) if cp_valid else math.nan,
            doppler_hz=float(_field(msg, "doMes", i)),
            cn0_dbhz=float(_field(msg, "cno", i)),
            lock_time_s=lock_ms / 1000.0,
            frequency_hz=frequency,
            cycle_slip=slip and cp_valid,
            half_cycle_resolved=half_valid,
            pseudorange_sigma_m=PR_STD_UNIT_M * 2.0 ** int(_field(msg, "prStd", i)),
            carrier_phase_sigma_cycles=CP_STD_UNIT_CYCLES * int(_field(msg, "cpStd", i)),
            doppler_sigma_hz=DO_STD_UNIT_HZ * 2.0 ** int(_field(msg, "doStd", i)),
        )

    # ----------------------------------------------------------------- RXM-SFRBX / SFRB
    def _sfrbx(self, msg: Any) -> list[Record]:
        gnss_id, sig_id, count = int(msg.gnssId), int(msg.sigId), int(msg.numWords)
        if gnss_id == 2 and sig_id == 1 and count == 8:
            return self._gal_inav(msg)
        if gnss_id == 3 and sig_id in _BDS_NAV_SIGNALS and count == 10:
            return self._bds_d1(msg)         # D1 (MEO/IGSO) or D2 (GEO)
        if gnss_id != 0 or sig_id != 0 or count != 10:
            self.skipped["sfrbx_not_gps_lnav"] += 1
            return []
        words, bad_word = gps_lnav.sfrbx_source_words(_dwords(msg, 10))
        if words is None:
            self.skipped["sfrbx_parity_error"] += 1
            log.debug("%s: GPS %d subframe word %d fails parity", self.receiver_id or "ubx",
                      int(msg.svId), bad_word + 1)
            return []
        return self._subframe(int(msg.svId), words)

    def _gal_inav(self, msg: Any) -> list[Record]:
        """Galileo E1-B I/NAV page (:mod:`insgps_ros.io.receivers.gal_inav`)."""
        word, why = gal_inav.sfrbx_word(_dwords(msg, 8))
        if word is None:
            self.skipped[f"sfrbx_galileo_{why.replace(' ', '_').replace('/', '_')}"] += 1
            return []
        eph = self._inav.add(int(msg.svId), word)
        return [eph] if eph is not None else []

    def _bds_d1(self, msg: Any) -> list[Record]:
        """BeiDou D1 subframe of a MEO/IGSO satellite (:mod:`bds_d1`) or D2 subframe of a GEO
        (C01-C05, C59-C63: :mod:`bds_d2`), B1I or B3I; words and parity are the same."""
        prn = int(msg.svId)
        # the sigId names D2 (B1I D2 1, B3I D2 10); receivers without sigId (M8: 0) by the PRN
        geo = int(msg.sigId) in _BDS_D2_SIGNALS or prn <= 5 or prn >= 59
        sub, why = bds_d1.subframe_bits(_dwords(msg, 10))
        if sub is None:
            self.skipped[f"sfrbx_beidou_{why.replace(' ', '_')}"] += 1
            log.debug("%s: BeiDou C%02d %s subframe refused: %s", self.receiver_id or "ubx", prn,
                      "D2" if geo else "D1", why)
            return []
        rejected = self._d2.rejected
        eph = self._d2.add(prn, sub) if geo else self._d1.add(prn, sub)
        if self._d2.rejected > rejected:
            self.skipped["sfrbx_beidou_d2_toc_not_toe"] += 1
        return [eph] if eph is not None else []

    def _sfrb(self, msg: Any) -> list[Record]:
        prn = int(msg.svid)
        if not 1 <= prn <= 32:
            self.skipped["sfrb_not_gps"] += 1
            return []
        words = [w & 0xFFFFFF for w in _dwords(msg, 10)]    # parity already checked by the receiver
        return self._subframe(prn, words)

    def _subframe(self, prn: int, words: list[int]) -> list[Record]:
        if gps_lnav.subframe_id(words) == 0:
            self.skipped["subframe_bad_preamble"] += 1
            return []
        page = gps_lnav.decode_page18(words)
        if page is not None:
            return [IonoUtcParameters(
                self.time_reference_ns, prn,
                (page["alpha0"], page["alpha1"], page["alpha2"], page["alpha3"]),
                (page["beta0"], page["beta1"], page["beta2"], page["beta3"]),
                page["a0_s"], page["a1_sps"], page["tot_s"], int(page["wnt_mod256"]), int(page["dt_ls_s"]),
                int(page["wnlsf_mod256"]), int(page["dn_day"]), int(page["dt_lsf_s"]))]
        eph = self._lnav.add(prn, words, self.time_reference_ns)
        return [eph] if eph is not None else []

    # ----------------------------------------------------------------- RXM-RAW (legacy)
    def _raw(self, msg: Any) -> list[Record]:
        gps_ns = from_week_tow(int(msg.week), int(msg.iTOW) / 1000.0)
        self._last_time_ns = gps_ns
        observations = []
        for i in range(1, int(msg.numSV) + 1):
            prn = int(_field(msg, "sv", i))
            system = GnssSystem.GPS if prn <= 32 else GnssSystem.SBAS
            quality = int(_field(msg, "mesQI", i))
            lli = int(_field(msg, "lli", i))
            had = self._legacy_locks.get(prn, False)
            # LEA-4T mesQI: >= 4 pseudorange and Doppler valid, >= 5 carrier too, < 6 "likely loss of
            # carrier lock in previous interval"
            phase_ok = quality >= 5
            self._legacy_locks[prn] = phase_ok
            observations.append(SignalObservation(
                system=system, prn=prn if system is GnssSystem.GPS else prn - 100, signal="1C",
                pseudorange_m=float(_field(msg, "prMes", i)) if quality >= 4 else math.nan,
                carrier_phase_cycles=float(_field(msg, "cpMes", i)) if phase_ok else math.nan,
                doppler_hz=float(_field(msg, "doMes", i)), cn0_dbhz=float(_field(msg, "cno", i)),
                frequency_hz=GPS_L1_HZ,
                cycle_slip=phase_ok and (bool(lli & 1) or not had or quality < 6)))
        return [ObservationEpoch(gps_ns=gps_ns, observations=observations, receiver_id=self.receiver_id,
                                 role=self.role)]

    # ----------------------------------------------------------------- NAV-PVT
    def _pvt(self, msg: Any) -> list[Record]:
        tow_s = int(msg.iTOW) / 1000.0
        reference = self.time_reference_ns
        if msg.validDate and msg.validTime:
            utc = dt.datetime(int(msg.year), int(msg.month), int(msg.day), int(msg.hour), int(msg.min),
                              int(msg.second), tzinfo=dt.UTC)
            reference = from_unix_ns(int(utc.timestamp()) * NS_PER_S, self.leap_seconds)
        gps_ns = from_week_tow(resolve_week(tow_s, reference), tow_s)
        if self._last_time_ns is None:
            self._last_time_ns = gps_ns
        fix = _PVT_FIX.get(int(msg.fixType), FixType.NO_FIX)
        if fix is FixType.FIX_3D:
            carrier = int(getattr(msg, "carrSoln", 0))
            fix = (FixType.RTK_FIXED if carrier == 2 else FixType.RTK_FLOAT if carrier == 1
                   else FixType.DGNSS if msg.diffSoln else FixType.FIX_3D)
        if not msg.gnssFixOk:
            fix = FixType.NO_FIX
        return [ReceiverFix(
            gps_ns=gps_ns, lat_rad=math.radians(float(msg.lat)), lon_rad=math.radians(float(msg.lon)),
            height_m=float(msg.height) / 1000.0, height_msl_m=float(msg.hMSL) / 1000.0,
            vel_l_mps=(float(msg.velE) / 1000.0, float(msg.velN) / 1000.0, -float(msg.velD) / 1000.0),
            fix_type=fix, num_sv=int(msg.numSV), horizontal_sigma_m=float(msg.hAcc) / 1000.0,
            vertical_sigma_m=float(msg.vAcc) / 1000.0, speed_sigma_mps=float(msg.sAcc) / 1000.0,
            pdop=float(msg.pDOP), source="NAV-PVT", receiver_id=self.receiver_id)]

    # ----------------------------------------------------------------- NAV-RELPOSNED
    def _relposned(self, msg: Any) -> list[Record]:
        if not msg.relPosValid:
            self.skipped["relposned_invalid"] += 1
            return []
        tow_s = int(msg.iTOW) / 1000.0
        gps_ns = from_week_tow(resolve_week(tow_s, self.time_reference_ns), tow_s)
        north, east, down = (float(msg.relPosN) / 100.0, float(msg.relPosE) / 100.0,
                             float(msg.relPosD) / 100.0)
        horizontal = math.hypot(north, east)
        if getattr(msg, "relPosHeadingValid", 0):
            heading = math.radians(float(msg.relPosHeading)) % (2 * math.pi)
            heading_sigma = math.radians(float(msg.accHeading))
        else:
            heading = math.atan2(east, north) % (2 * math.pi)
            heading_sigma = math.nan
        acc_d = float(msg.accD) / 1000.0
        return [AntennaHeading(
            gps_ns=gps_ns, heading_rad=heading, pitch_rad=math.atan2(-down, horizontal),
            heading_sigma_rad=heading_sigma,
            pitch_sigma_rad=acc_d / horizontal if horizontal > 0 else math.nan,
            baseline_length_m=float(msg.relPosLength) / 100.0, baseline_enu_m=(east, north, -down),
            carrier_fixed=int(msg.carrSoln) == 2, receiver_id=self.receiver_id)]

    # ----------------------------------------------------------------- TIM-TP
    def _timtp(self, msg: Any) -> list[Record]:
        tow_ms = int(msg.towMS) + float(msg.towSubMS)
        pulse_ns = int(msg.week) * 604_800 * NS_PER_S + round(tow_ms * 1e6)
        utc_based = int(msg.timeBase) == 1
        if utc_based:
            pulse_ns += self.leap_seconds * NS_PER_S
        quantization = 0.0 if getattr(msg, "qErrInvalid", 0) else int(msg.qErr) * 1e-12
        return [TimePulse(pulse_gps_ns=pulse_ns, quantization_error_s=quantization, utc_based=utc_based)]


_PVT_FIX = {0: FixType.NO_FIX, 1: FixType.DEAD_RECKONING, 2: FixType.FIX_2D, 3: FixType.FIX_3D,
            4: FixType.GNSS_DEAD_RECKONING, 5: FixType.TIME_ONLY}

_HANDLERS = {
    "RXM-RAWX": UbxDecoder._rawx, "RXM-SFRBX": UbxDecoder._sfrbx, "RXM-RAW": UbxDecoder._raw,
    "RXM-SFRB": UbxDecoder._sfrb, "NAV-PVT": UbxDecoder._pvt, "NAV-RELPOSNED": UbxDecoder._relposned,
    "TIM-TP": UbxDecoder._timtp,
}
