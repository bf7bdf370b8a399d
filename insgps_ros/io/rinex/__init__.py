"""RINEX 2.11 and 3.x readers: observations (streamed) and GPS broadcast navigation.

- :func:`read_obs` streams :class:`~insgps_ros.nav.gnss.types.ObservationEpoch` from an
  observation file or binary stream (plain, gzip, bzip2, zip, Unix-compress or Hatanaka), in
  constant memory.
- :func:`read_obs_header` gives the header (version, marker, APPROX POSITION XYZ, observation types
  per system, interval, first observation time, time system).
- :func:`read_nav` gives the GPS LNAV ephemerides; :func:`read_nav_file` also the header, the
  Klobuchar coefficients and the counts of skipped records by reason.

Observation codes become the project's signal codes (RINEX 3 code without the type letter, see
:mod:`.codes` for RINEX 2 types). Every bad record is either skipped and counted in the reader's
``stats`` (with its line, logged once per reason) or, for structure the reader cannot recover from
(a bad header), refused with a DataError naming the file and line.
"""

from __future__ import annotations

from insgps_ros.io.rinex.header import RinexHeader
from insgps_ros.io.rinex.nav import NavResult, read_nav_file
from insgps_ros.io.rinex.obs import ObsReader, read_obs, read_obs_header
from insgps_ros.io.rinex.obs_layout import ObsEvent
from insgps_ros.io.rinex.source import Source
from insgps_ros.io.rinex.stats import ReadStats
from insgps_ros.nav.gnss.types import GpsEphemeris


def read_nav(source: Source, *, strict: bool = False) -> list[GpsEphemeris]:
    """The GPS LNAV ephemerides of a RINEX 2/3 navigation file or byte stream, in file order."""
    return read_nav_file(source, strict=strict).ephemerides


__all__ = [
    "NavResult",
    "ObsEvent",
    "ObsReader",
    "ReadStats",
    "RinexHeader",
    "Source",
    "read_nav",
    "read_nav_file",
    "read_obs",
    "read_obs_header",
]
