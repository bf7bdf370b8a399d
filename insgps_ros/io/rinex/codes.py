"""RINEX observation codes: RINEX 2 -> RINEX 3 mapping, and carrier frequencies.

The project's signals are RINEX 3 codes without the type letter (``"1C"`` = GPS L1 C/A), see
:mod:`insgps_ros.nav.gnss.types`. RINEX 2 types name only the band, so each is mapped to the
RINEX 3 tracking code that receivers writing RINEX 2 actually used (the same choices as RTKLIB's
RINEX 2 reader):

=========  ===========================  =================================================
RINEX 2    GPS                          other systems
=========  ===========================  =================================================
C1 L1 D1   1C (L1 C/A)                  R: 1C, E: 1X, J: 1C, S: 1C
S1
P1         1W (L1 P(Y), semi-codeless)  R: 1P
C2         2X (L2C)                     J: 2X, C: 2I (RINEX 2.12 B1)
L2 D2 S2   2W (L2 P(Y))                 R: 2P, J: 2X, C: 2I (B1)
P2         2W                           R: 2P
C5 L5 ...  5X                           E: 5X, J: 5X, S: 5X
C6 L6 ...  --                           E: 6X, J: 6X, C: 6I
C7 L7 ...  --                           E: 7X, C: 7I
C8 L8 ...  --                           E: 8X
=========  ===========================  =================================================

So RINEX 2 ``C1``, ``L1``, ``D1``, ``S1`` become one ``"1C"`` signal and ``P2``, ``L2``, ``D2``,
``S2`` one ``"2W"`` signal. A type with no mapping for a system is ignored for that system
(counted by the reader). Observation type ``X`` (receiver channel number, RINEX 3.02+) is not an
observable and is ignored.
"""

from __future__ import annotations

import math

from insgps_ros.nav.gnss import signals
from insgps_ros.nav.gnss.types import GnssSystem

# RINEX 3 observation types the project stores (C pseudorange, L carrier, D Doppler, S C/N0).
OBSERVABLE_TYPES = frozenset("CLDS")

_BAND1 = {"G": "1C", "R": "1C", "E": "1X", "J": "1C", "S": "1C"}
_RINEX2_MAP: dict[str, dict[str, str]] = {
    "C1": _BAND1, "L1": _BAND1, "D1": _BAND1, "S1": _BAND1,
    "P1": {"G": "1W", "R": "1P"},
    "C2": {"G": "2X", "J": "2X", "C": "2I"},
    "L2": {"G": "2W", "R": "2P", "J": "2X", "C": "2I"},
    "D2": {"G": "2W", "R": "2P", "J": "2X", "C": "2I"},
    "S2": {"G": "2W", "R": "2P", "J": "2X", "C": "2I"},
    "P2": {"G": "2W", "R": "2P"},
}
for _band, _targets in (("5", {"G": "5X", "E": "5X", "J": "5X", "S": "5X"}),
                        ("6", {"E": "6X", "J": "6X", "C": "6I"}),
                        ("7", {"E": "7X", "C": "7I"}),
                        ("8", {"E": "8X"})):
    for _letter in "CLDS":
        _RINEX2_MAP[_letter + _band] = _targets


def rinex2_to_rinex3(obs_type: str, system: str) -> str | None:
    """RINEX 2 observation type (``"P1"``) for a system letter -> RINEX 3 code (``"C1W"``)."""
    target = _RINEX2_MAP.get(obs_type, {}).get(system)
    if target is None:
        return None
    letter = "C" if obs_type[0] == "P" else obs_type[0]
    return letter + target


def carrier_frequency_hz(system: str, signal: str, glonass_k: int | None = None) -> float:
    """Carrier frequency of a signal (``"1C"``) of a system letter; nan when unknown
    (the table: :mod:`insgps_ros.nav.gnss.signals`)."""
    try:
        gnss = GnssSystem.from_rinex_letter(system)
    except ValueError:
        return math.nan
    return signals.carrier_frequency_hz(gnss, signal, glonass_k)
