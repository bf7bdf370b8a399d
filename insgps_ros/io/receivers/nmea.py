"""NMEA 0183 sentences (parsed by pynmeagps) -> receiver fixes, headings, error estimates.

- GGA -> :class:`ReceiverFix` (ellipsoidal height = altitude above MSL + geoid separation; the fix
  quality mapped to :class:`FixType`; HDOP).
- RMC -> :class:`ReceiverFix` with the ground velocity (knots and course over ground -> East,
  North; Up unknown) and the date, which later time-of-day-only sentences use.
- ZDA -> the date and time (no record).
- HDT, THS -> :class:`AntennaHeading` (heading true, clockwise from North; THS mode ``V`` invalid
  sentences are counted and skipped). They carry no time: they take the time of the last
  time-carrying sentence, which receivers send for the same epoch just before.
- GST -> :class:`PositionErrorEstimate`.

Time: NMEA gives UTC; GPS time = UTC + leap seconds (config or the receiver). A time of day needs a
date: from the last RMC/ZDA, else from ``reference_gps_ns`` (pass the system clock for a live
receiver); without either a sentence is counted as ``no_date`` and skipped, rather than stamped
with a guessed day.
"""

from __future__ import annotations

import datetime as dt
import logging
import math
from collections import Counter
from typing import Any

from insgps_ros.io.receivers.types import FixType, PositionErrorEstimate, ReceiverFix
from insgps_ros.nav.gnss.types import AntennaHeading
from insgps_ros.nav.gpstime import DEFAULT_LEAP_SECONDS, NS_PER_S, from_unix_ns, to_unix_ns

log = logging.getLogger(__name__)

Record = ReceiverFix | AntennaHeading | PositionErrorEstimate

KNOT_MPS = 1852.0 / 3600.0
NS_PER_DAY = 86_400 * NS_PER_S

GGA_QUALITY = {0: FixType.NO_FIX, 1: FixType.FIX_3D, 2: FixType.DGNSS, 3: FixType.FIX_3D,
               4: FixType.RTK_FIXED, 5: FixType.RTK_FLOAT, 6: FixType.ESTIMATED, 7: FixType.ESTIMATED,
               8: FixType.ESTIMATED}
RMC_MODE = {"N": FixType.NO_FIX, "A": FixType.FIX_3D, "D": FixType.DGNSS, "E": FixType.ESTIMATED,
            "F": FixType.RTK_FLOAT, "R": FixType.RTK_FIXED, "M": FixType.ESTIMATED,
            "S": FixType.ESTIMATED, "P": FixType.FIX_3D}


def _num(value: Any) -> float:
    """A pynmeagps field as float; empty fields ('') are nan."""
    if value is None or value == "":
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


class NmeaDecoder:
    """Stateful mapping of one receiver's NMEA sentences; :meth:`decode` -> 0..n records."""

    def __init__(self, receiver_id: str = "", reference_gps_ns: int | None = None,
                 leap_seconds: int = DEFAULT_LEAP_SECONDS) -> None:
        self.receiver_id = receiver_id
        self.leap_seconds = leap_seconds
        self.decoded: Counter[str] = Counter()    # messages mapped, by identity
        self.skipped: Counter[str] = Counter()    # what was not usable, by reason
        self._reference_utc_ns = (to_unix_ns(reference_gps_ns, leap_seconds)
                                  if reference_gps_ns is not None else None)
        self._last_gps_ns: int | None = None
        self.time_stamps = 0                      # sentences that carried a usable time (timebase labels)

    @property
    def last_time_gps_ns(self) -> int | None:
        """GPS time of the last sentence that carried a usable time (ZDA, RMC, GGA, GST)."""
        return self._last_gps_ns

    def decode(self, message: Any) -> list[Record]:
        identity = str(getattr(message, "msgID", ""))
        handler = _HANDLERS.get(identity)
        if handler is None:
            return []
        try:
            records = handler(self, message)
        except (AttributeError, TypeError, ValueError) as err:
            self.skipped[f"{identity}_unusable"] += 1
            log.debug("%s: %s not mapped: %s", self.receiver_id or "nmea", identity, err)
            return []
        self.decoded[identity] += 1
        return records

    # ----------------------------------------------------------------- time
    def _set_date(self, date: Any, tod: Any) -> int | None:
        if not isinstance(date, dt.date) or not isinstance(tod, dt.time):
            return None
        utc = dt.datetime.combine(date, tod, tzinfo=dt.UTC)
        utc_ns = int(utc.timestamp()) * NS_PER_S + tod.microsecond * 1000
        self._reference_utc_ns = utc_ns
        return self._stamp(utc_ns)

    def _time_of_day(self, tod: Any) -> int | None:
        """GPS ns of a UTC time of day, on the day that puts it nearest the reference."""
        if not isinstance(tod, dt.time):
            self.skipped["no_time"] += 1
            return None
        if self._reference_utc_ns is None:
            self.skipped["no_date"] += 1
            return None
        ref = self._reference_utc_ns
        tod_ns = ((tod.hour * 60 + tod.minute) * 60 + tod.second) * NS_PER_S + tod.microsecond * 1000
        day_start = ref - ref % NS_PER_DAY
        utc_ns = min((day_start + k * NS_PER_DAY + tod_ns for k in (-1, 0, 1)), key=lambda t: abs(t - ref))
        self._reference_utc_ns = utc_ns
        return self._stamp(utc_ns)

    def _stamp(self, utc_ns: int) -> int:
        gps_ns = from_unix_ns(utc_ns, self.leap_seconds)
        self._last_gps_ns = gps_ns
        self.time_stamps += 1
        return gps_ns

    # ----------------------------------------------------------------- sentences
    def _gga(self, msg: Any) -> list[Record]:
        gps_ns = self._time_of_day(msg.time)
        lat, lon = _num(msg.lat), _num(msg.lon)
        if gps_ns is None:
            return []
        if not (math.isfinite(lat) and math.isfinite(lon)):
            self.skipped["GGA_no_position"] += 1
            return []
        msl = _num(msg.alt)
        separation = _num(msg.sep)
        quality = int(_num(msg.quality)) if math.isfinite(_num(msg.quality)) else 0
        return [ReceiverFix(
            gps_ns=gps_ns, lat_rad=math.radians(lat), lon_rad=math.radians(lon),
            height_m=msl + separation if math.isfinite(separation) else math.nan, height_msl_m=msl,
            fix_type=GGA_QUALITY.get(quality, FixType.NO_FIX),
            num_sv=int(_num(msg.numSV)) if math.isfinite(_num(msg.numSV)) else 0,
            hdop=_num(msg.HDOP), source="GGA", receiver_id=self.receiver_id)]

    def _rmc(self, msg: Any) -> list[Record]:
        gps_ns = self._set_date(msg.date, msg.time)
        if gps_ns is None:
            gps_ns = self._time_of_day(msg.time)
        lat, lon = _num(msg.lat), _num(msg.lon)
        if gps_ns is None:
            return []
        if msg.status != "A" or not (math.isfinite(lat) and math.isfinite(lon)):
            self.skipped["RMC_invalid"] += 1
            return []
        speed = _num(msg.spd) * KNOT_MPS
        course = math.radians(_num(msg.cog))
        vel = ((speed * math.sin(course), speed * math.cos(course), math.nan) if math.isfinite(course)
               else (math.nan, math.nan, math.nan))
        mode = str(getattr(msg, "posMode", "") or "A")
        return [ReceiverFix(
            gps_ns=gps_ns, lat_rad=math.radians(lat), lon_rad=math.radians(lon), vel_l_mps=vel,
            fix_type=RMC_MODE.get(mode, FixType.FIX_3D), source="RMC", receiver_id=self.receiver_id)]

    def _zda(self, msg: Any) -> list[Record]:
        try:
            date = dt.date(int(msg.year), int(msg.month), int(msg.day))
        except (TypeError, ValueError):
            self.skipped["ZDA_no_date"] += 1
            return []
        self._set_date(date, msg.time)
        return []

    def _heading(self, degrees: float, valid: bool, name: str) -> list[Record]:
        if not valid or not math.isfinite(degrees):
            self.skipped[f"{name}_invalid"] += 1
            return []
        if self._last_gps_ns is None:
            self.skipped["no_time"] += 1
            return []
        return [AntennaHeading(gps_ns=self._last_gps_ns, heading_rad=math.radians(degrees) % (2 * math.pi),
                               receiver_id=self.receiver_id)]

    def _hdt(self, msg: Any) -> list[Record]:
        return self._heading(_num(msg.headingT), True, "HDT")

    def _ths(self, msg: Any) -> list[Record]:
        return self._heading(_num(msg.headt), str(msg.mi) == "A", "THS")  # not E (dead reckoning)

    def _gst(self, msg: Any) -> list[Record]:
        gps_ns = self._time_of_day(msg.time)
        if gps_ns is None:
            return []
        return [PositionErrorEstimate(
            gps_ns=gps_ns, range_rms_m=_num(msg.rangeRms), semi_major_m=_num(msg.stdMajor),
            semi_minor_m=_num(msg.stdMinor), orientation_rad=math.radians(_num(msg.orient)),
            sigma_lat_m=_num(msg.stdLat), sigma_lon_m=_num(msg.stdLong), sigma_height_m=_num(msg.stdAlt),
            receiver_id=self.receiver_id)]


_HANDLERS = {"GGA": NmeaDecoder._gga, "RMC": NmeaDecoder._rmc, "ZDA": NmeaDecoder._zda,
             "HDT": NmeaDecoder._hdt, "THS": NmeaDecoder._ths, "GST": NmeaDecoder._gst}
