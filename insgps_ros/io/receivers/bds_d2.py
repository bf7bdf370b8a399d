"""BeiDou D2 navigation message (GEO satellites C01-C05, C59-C63) -> broadcast ephemeris.

BDS-SIS-ICD B1I 3.0 (2019) section 5.3: D2 runs at 500 bit/s; a frame of five 300-bit subframes
takes 3 s, and subframe 1 carries the clock and ephemeris spread over pages 1-10 of ten
consecutive frames (30 s; page 2 holds no ephemeris field). Words, preamble, subframe ID, SOW
and BCH(15,11,1) parity are as in D1 (:func:`bds_d1.subframe_bits` checks them); word 2 carries
the page number Pnum at bits 43-46 (offset 42). Many fields are split over two pages (a1, Cuc,
e, Cic, i0, OMEGA-dot, omega): they are joined most significant part first.

The field positions below (bit offsets in each 300-bit page, as in :mod:`bds_d1`) are those of
RTKLIB 2.4.3's rcvraw.c decode_bds_d2, which follows the ICD's figure 5-16 ("Bit allocation of
subframe 1 page 1-10, D2"); u-blox RXM-SFRBX delivers the words of a GEO subframe like those of
D1 (10 words, 30 bits right-aligned). No real capture at hand holds D2 pages (walk_0827 has no
GEO in view on B3I D1 or D2), so the tests build pages from real GEO ephemerides of a RINEX
file (see tests/io/receivers/test_bds_d2.py); what that checks and what not is in the README.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from insgps_ros.io.receivers.bds_d1 import BDS_PI, SUBFRAME_BITS
from insgps_ros.io.receivers.gps_lnav import URA_M
from insgps_ros.nav.gnss.types import GnssSystem, GpsEphemeris

PAGES = (1, 3, 4, 5, 6, 7, 8, 9, 10)          # subframe-1 pages with ephemeris fields
PAGE_SECONDS = 3                               # one D2 frame per page
PNUM = (42, 4)
SOW = ((18, 8), (30, 12))

# name -> (parts ((page, offset, bits), ...) most significant first, signed, scale exponent, semicircles)
D2_FIELDS: dict[str, tuple[tuple[tuple[int, int, int], ...], bool, int, bool]] = {
    "sath1": (((1, 46, 1),), False, 0, False),
    "aodc": (((1, 47, 5),), False, 0, False),
    "urai": (((1, 60, 4),), False, 0, False),
    "week": (((1, 64, 13),), False, 0, False),
    "toc": (((1, 77, 5), (1, 90, 12)), False, 3, False),
    "tgd1": (((1, 102, 10),), True, 0, False),
    "tgd2": (((1, 120, 10),), True, 0, False),
    "a0": (((3, 100, 12), (3, 120, 12)), True, -33, False),
    "a1": (((3, 132, 4), (4, 46, 6), (4, 60, 12)), True, -50, False),
    "a2": (((4, 72, 10), (4, 90, 1)), True, -66, False),
    "aode": (((4, 91, 5),), False, 0, False),
    "delta_n": (((4, 96, 16),), True, -43, True),
    "cuc": (((4, 120, 14), (5, 46, 4)), True, -31, False),
    "m0": (((5, 50, 2), (5, 60, 22), (5, 90, 8)), True, -31, True),
    "cus": (((5, 98, 14), (5, 120, 4)), True, -31, False),
    "e": (((5, 124, 10), (6, 46, 6), (6, 60, 16)), False, -33, False),
    "sqrt_a": (((6, 76, 6), (6, 90, 22), (6, 120, 4)), False, -19, False),
    "cic": (((6, 124, 10), (7, 46, 6), (7, 60, 2)), True, -31, False),
    "cis": (((7, 62, 18),), True, -31, False),
    "toe": (((7, 80, 2), (7, 90, 15)), False, 3, False),
    "i0": (((7, 105, 7), (7, 120, 14), (8, 46, 6), (8, 60, 5)), True, -31, True),
    "crc": (((8, 65, 17), (8, 90, 1)), True, -6, False),
    "crs": (((8, 91, 18),), True, -6, False),
    "omega_dot": (((8, 109, 3), (8, 120, 16), (9, 46, 5)), True, -43, True),
    "omega0": (((9, 51, 1), (9, 60, 22), (9, 90, 9)), True, -31, True),
    "omega": (((9, 99, 13), (9, 120, 14), (10, 46, 5)), True, -31, True),
    "idot": (((10, 51, 1), (10, 60, 13)), True, -43, True),
}


def _get(sub: int, start: int, count: int) -> int:
    return (sub >> (SUBFRAME_BITS - start - count)) & ((1 << count) - 1)


def page_header(sub: int) -> tuple[int, int, int]:
    """(subframe ID, page number, SOW s) of a parity-checked D2 subframe."""
    sow = (_get(sub, *SOW[0]) << SOW[1][1]) | _get(sub, *SOW[1])
    return _get(sub, 15, 3), _get(sub, *PNUM), sow


def decode_pages(pages: dict[int, int]) -> dict[str, float]:
    """The ephemeris fields of subframe-1 pages {page number: 300-bit page} (every one of PAGES)."""
    out: dict[str, float] = {}
    for name, (parts, signed, exp, semicircles) in D2_FIELDS.items():
        raw, bits = 0, 0
        for page, start, count in parts:
            raw = (raw << count) | _get(pages[page], start, count)
            bits += count
        if signed and raw & (1 << (bits - 1)):
            raw -= 1 << bits
        value = math.ldexp(float(raw), exp)
        out[name] = value * BDS_PI if semicircles else value
    return out


@dataclass
class D2Assembler:
    """Collects subframe-1 pages per GEO satellite; emits an ephemeris when pages 1, 3-10 of one
    30 s cycle are there (SOW 3 s per page apart, as RTKLIB checks) and toc equals toe (the ICD
    sends both for the same epoch; a mismatch means pages of two different data sets)."""

    _pages: dict[int, dict[int, tuple[int, int]]] = field(default_factory=dict)   # prn -> pnum -> (sow, bits)
    _emitted: dict[int, tuple[float, float, int]] = field(default_factory=dict)
    rejected: int = 0           # complete page sets refused (toc != toe)

    def add(self, prn: int, sub: int) -> GpsEphemeris | None:
        sub_id, pnum, sow = page_header(sub)
        if sub_id != 1 or pnum not in PAGES:
            return None
        pages = self._pages.setdefault(prn, {})
        pages[pnum] = (sow, sub)
        if pnum != PAGES[-1]:
            return None
        start = sow - PAGE_SECONDS * (PAGES[-1] - 1)
        if not all(n in pages and pages[n][0] == start + PAGE_SECONDS * (n - 1) for n in PAGES):
            return None
        f = decode_pages({n: pages[n][1] for n in PAGES})
        if f["toc"] != f["toe"]:
            self.rejected += 1
            return None
        key = (f["toe"], f["toc"], int(f["aode"]))
        if self._emitted.get(prn) == key:
            return None
        self._emitted[prn] = key
        week = int(f["week"])
        toe = f["toe"]
        toe_week = week - 1 if toe - start > 302400 else week + 1 if toe - start < -302400 else week
        return GpsEphemeris(
            prn=prn, week=toe_week, toe_s=toe, toc_s=f["toc"], sqrt_a_sqrtm=f["sqrt_a"],
            eccentricity=f["e"], i0_rad=f["i0"], omega0_rad=f["omega0"], omega_rad=f["omega"],
            m0_rad=f["m0"], delta_n_radps=f["delta_n"], idot_radps=f["idot"],
            omega_dot_radps=f["omega_dot"], cuc_rad=f["cuc"], cus_rad=f["cus"], crc_m=f["crc"],
            crs_m=f["crs"], cic_rad=f["cic"], cis_rad=f["cis"], af0_s=f["a0"], af1_sps=f["a1"],
            af2_sps2=f["a2"], tgd_s=f["tgd1"] * 1e-10, iode=int(f["aode"]), iodc=int(f["aodc"]),
            health=int(f["sath1"]), ura_m=URA_M[int(f["urai"])], fit_interval_h=4.0,
            transmission_tow_s=float(start), system=GnssSystem.BEIDOU)
