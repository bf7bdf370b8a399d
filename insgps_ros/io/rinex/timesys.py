"""RINEX time tags -> GPS time (integer ns since 1980-01-06 GPST), exactly.

RINEX writes epochs as calendar fields with seconds to 7 decimals (observations) or whole
seconds (navigation). Converting through floats drifts by up to ~100 ns over a day; here the
seconds are read as a decimal string and every step is integer arithmetic.

Time systems (RINEX 3.04 section 3.7, RINEX 2.11 section 9.1): GPS, QZS, IRN and GAL time tags are
taken as GPS time (QZSST and IRNWT are steered to GPST; GST differs from GPST by the broadcast
GGTO, a few ns, below the 100 ns resolution of a RINEX observation time tag). BDT = GPST - 14 s.
GLO (RINEX writes GLONASS time tags in UTC(SU), not Moscow time) and UTC need GPS - UTC leap
seconds, taken from the table of :mod:`insgps_ros.nav.gpstime` (IERS Bulletin C), not from the
file's LEAP SECONDS record, which some writers leave stale.
"""

from __future__ import annotations

import datetime as dt

from insgps_ros.nav.gpstime import GPS_MINUS_BDT_S, NS_PER_S, leap_seconds_at

_GPS_EPOCH_ORDINAL = dt.date(1980, 1, 6).toordinal()
NS_PER_DAY = 86_400 * NS_PER_S
BDT_TO_GPS_NS = GPS_MINUS_BDT_S * NS_PER_S

# Time systems whose tags are GPS time to RINEX resolution.
GPS_LIKE = frozenset({"GPS", "GAL", "QZS", "IRN"})
KNOWN_TIME_SYSTEMS = GPS_LIKE | {"BDT", "GLO", "UTC"}
# Default time system of a single-system file (RINEX 3.04 table A2 "TIME OF FIRST OBS").
DEFAULT_TIME_SYSTEM = {"G": "GPS", "R": "GLO", "E": "GAL", "C": "BDT", "J": "QZS", "I": "IRN",
                       "S": "GPS", " ": "GPS"}


def seconds_text_to_ns(text: str) -> int:
    """A non-negative decimal seconds field ("30.0000000", "4", "59.5") -> integer ns, exactly.

    Raises ValueError for anything else (embedded blanks, signs, exponents, more than 9 decimals
    that are not zeros).
    """
    s = text.strip()
    whole, _, frac = s.partition(".")
    if not whole and not frac:
        raise ValueError(f"no seconds in {text!r}")
    if not (whole == "" or whole.isdigit()) or not (frac == "" or frac.isdigit()):
        raise ValueError(f"not a seconds value: {text!r}")
    if len(frac) > 9:
        if frac[9:].strip("0"):
            raise ValueError(f"seconds finer than 1 ns: {text!r}")
        frac = frac[:9]
    return int(whole or "0") * NS_PER_S + int(frac.ljust(9, "0") or "0")


def calendar_to_ns(year: int, month: int, day: int, hour: int, minute: int, sec_ns: int) -> int:
    """Calendar fields in a continuous time scale -> ns since 1980-01-06 00:00:00 of that scale.

    Raises ValueError for an impossible date or a field out of range (second 60 is allowed for a
    leap second of a UTC-tagged file).
    """
    date = dt.date(year, month, day)
    if not (0 <= hour <= 23 and 0 <= minute <= 59 and 0 <= sec_ns < 61 * NS_PER_S):
        raise ValueError(f"time of day out of range: {hour:02d}:{minute:02d}:{sec_ns / NS_PER_S}")
    days = date.toordinal() - _GPS_EPOCH_ORDINAL
    return days * NS_PER_DAY + (hour * 3600 + minute * 60) * NS_PER_S + sec_ns


def to_gps_ns(year: int, month: int, day: int, hour: int, minute: int, sec_ns: int,
              time_system: str) -> int:
    """A RINEX time tag in ``time_system`` -> GPS ns. ValueError for an unknown time system."""
    ns = calendar_to_ns(year, month, day, hour, minute, sec_ns)
    if time_system in GPS_LIKE:
        return ns
    if time_system == "BDT":
        return ns + BDT_TO_GPS_NS
    if time_system in ("GLO", "UTC"):
        return ns + leap_seconds_at(dt.date(year, month, day)) * NS_PER_S
    raise ValueError(f"unknown time system {time_system!r}")


def full_year(two_digit_year: int) -> int:
    """RINEX 2 two-digit year: 80-99 -> 1980-1999, 00-79 -> 2000-2079 (RINEX 2.11 section 6.5)."""
    if not 0 <= two_digit_year <= 99:
        raise ValueError(f"two-digit year out of range: {two_digit_year}")
    return two_digit_year + (1900 if two_digit_year >= 80 else 2000)
