"""GPS time in integer nanoseconds since the GPS epoch (1980-01-06T00:00:00 GPST).

Integer nanoseconds keep 640 Hz sample times exact over any mission; float seconds of week are
used only at the boundaries (files, receiver messages).
"""

from __future__ import annotations

NS_PER_S = 1_000_000_000
SECONDS_PER_WEEK = 604_800
NS_PER_WEEK = SECONDS_PER_WEEK * NS_PER_S
# GPS - UTC in seconds since 2017-01-01; the config (or the receiver) overrides it.
DEFAULT_LEAP_SECONDS = 18
# Unix time of the GPS epoch, 1980-01-06T00:00:00 UTC.
GPS_EPOCH_UNIX_S = 315_964_800


def from_week_tow(week: int, tow_s: float) -> int:
    """GPS week and seconds of week -> ns since the GPS epoch (tow rounded to the nearest ns)."""
    return int(week) * NS_PER_WEEK + round(tow_s * NS_PER_S)


def to_week_tow(gps_ns: int) -> tuple[int, float]:
    """ns since the GPS epoch -> (week, seconds of week)."""
    week, rem = divmod(int(gps_ns), NS_PER_WEEK)
    return week, rem / NS_PER_S


def to_seconds(gps_ns: int) -> float:
    """ns since the GPS epoch -> float seconds since the GPS epoch (for arithmetic on short spans)."""
    return gps_ns / NS_PER_S


def to_unix_ns(gps_ns: int, leap_seconds: int = DEFAULT_LEAP_SECONDS) -> int:
    """GPS time -> UTC as ns since the Unix epoch (what ROS time holds)."""
    return int(gps_ns) + (GPS_EPOCH_UNIX_S - leap_seconds) * NS_PER_S


def from_unix_ns(unix_ns: int, leap_seconds: int = DEFAULT_LEAP_SECONDS) -> int:
    """UTC ns since the Unix epoch -> GPS ns since the GPS epoch."""
    return int(unix_ns) - (GPS_EPOCH_UNIX_S - leap_seconds) * NS_PER_S


def resolve_week(tow_s: float, reference_gps_ns: int) -> int:
    """Full GPS week for a time of week, choosing the week that puts it nearest the reference.

    Handles a time of week just before/after a week boundary relative to the reference time.
    """
    ref_week, ref_tow = to_week_tow(reference_gps_ns)
    dt = tow_s - ref_tow
    if dt > SECONDS_PER_WEEK / 2:
        return ref_week - 1
    if dt < -SECONDS_PER_WEEK / 2:
        return ref_week + 1
    return ref_week
