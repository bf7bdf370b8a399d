"""Galileo I/NAV (E1-B) navigation pages -> broadcast ephemeris (Galileo OS SIS ICD 2.0, 4.3.5).

A nominal I/NAV page is an even part (even/odd 0, page type, 112 data bits, tail) and an odd
part (even/odd 1, page type, 16 data bits, OSNMA, SAR, spare, CRC-24Q, reserved, tail), sent in
2 s. The 128 data bits form one word whose first 6 bits are its type; word types 1-4 carry the
ephemeris (each with IODnav), 5 the ionosphere, BGDs, health, week and time of week. The CRC-24Q
covers both parts' first 114 and 82 bits (ICD 4.3.2.2).

u-blox RXM-SFRBX (gnssId 2, sigId 1 E1-B, 8 words) packs the even part into words 0-3 and the odd
part into words 4-7, each 120-bit part left-aligned in 128 bits (u-blox F9 interface
description, "Galileo E1-B I/NAV"; RTKLIB ublox.c decode_gal_inav reads it the same way).
Field layout: the table :data:`INAV_FIELDS` (word type, name, bits, signed, scale, semicircles).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pyrtcm

from insgps_ros.nav.gnss.types import GnssSystem, GpsEphemeris

GAL_PI = 3.1415926535898
GST_WEEK_OFFSET = 1024             # GST week 0 began at GPS week 1024 (1999-08-22)

# (word type, name, bits, signed, scale exponent, semicircles, multiplier) after the 6-bit type
INAV_FIELDS: dict[int, tuple[tuple[str, int, bool, int, bool, float], ...]] = {
    1: (("iodnav", 10, False, 0, False, 1.0), ("toe_s", 14, False, 0, False, 60.0),
        ("m0_rad", 32, True, -31, True, 1.0), ("eccentricity", 32, False, -33, False, 1.0),
        ("sqrt_a_sqrtm", 32, False, -19, False, 1.0)),
    2: (("iodnav", 10, False, 0, False, 1.0), ("omega0_rad", 32, True, -31, True, 1.0),
        ("i0_rad", 32, True, -31, True, 1.0), ("omega_rad", 32, True, -31, True, 1.0),
        ("idot_radps", 14, True, -43, True, 1.0)),
    3: (("iodnav", 10, False, 0, False, 1.0), ("omega_dot_radps", 24, True, -43, True, 1.0),
        ("delta_n_radps", 16, True, -43, True, 1.0), ("cuc_rad", 16, True, -29, False, 1.0),
        ("cus_rad", 16, True, -29, False, 1.0), ("crc_m", 16, True, -5, False, 1.0),
        ("crs_m", 16, True, -5, False, 1.0), ("sisa", 8, False, 0, False, 1.0)),
    4: (("iodnav", 10, False, 0, False, 1.0), ("svid", 6, False, 0, False, 1.0),
        ("cic_rad", 16, True, -29, False, 1.0), ("cis_rad", 16, True, -29, False, 1.0),
        ("toc_s", 14, False, 0, False, 60.0), ("af0_s", 31, True, -34, False, 1.0),
        ("af1_sps", 21, True, -46, False, 1.0), ("af2_sps2", 6, True, -59, False, 1.0)),
    5: (("ai0", 11, False, 0, False, 1.0), ("ai1", 11, True, 0, False, 1.0), ("ai2", 14, True, 0, False, 1.0),
        ("region", 5, False, 0, False, 1.0), ("bgd_e1e5a_s", 10, True, -32, False, 1.0),
        ("bgd_e1e5b_s", 10, True, -32, False, 1.0), ("e5b_hs", 2, False, 0, False, 1.0),
        ("e1b_hs", 2, False, 0, False, 1.0), ("e5b_dvs", 1, False, 0, False, 1.0),
        ("e1b_dvs", 1, False, 0, False, 1.0), ("wn", 12, False, 0, False, 1.0),
        ("tow_s", 20, False, 0, False, 1.0)),
}


def _bits(data: int, total: int, start: int, count: int, signed: bool = False) -> int:
    value = (data >> (total - start - count)) & ((1 << count) - 1)
    if signed and value & (1 << (count - 1)):
        value -= 1 << count
    return value


def sisa_m(index: int) -> float:
    """Signal-in-space accuracy (m) of a SISA index (OS SIS ICD table 89); NaN for 255 (NAPA)."""
    if index < 50:
        return index * 0.01
    if index < 75:
        return 0.5 + (index - 50) * 0.02
    if index < 100:
        return 1.0 + (index - 75) * 0.04
    if index < 126:
        return 2.0 + (index - 100) * 0.16
    return math.nan


def sfrbx_word(dwords: list[int]) -> tuple[int | None, str]:
    """(the 128-bit I/NAV word of a nominal page, "") or (None, why) for an alert page, a
    wrong even/odd order or a failed CRC."""
    if len(dwords) < 8:
        return None, "short"
    even = 0
    odd = 0
    for d in dwords[:4]:
        even = (even << 32) | (d & 0xFFFFFFFF)
    for d in dwords[4:8]:
        odd = (odd << 32) | (d & 0xFFFFFFFF)
    if _bits(even, 128, 0, 1) != 0 or _bits(odd, 128, 0, 1) != 1:
        return None, "even/odd"
    if _bits(even, 128, 1, 1) or _bits(odd, 128, 1, 1):
        return None, "alert page"
    # CRC-24Q over 114 even + 82 odd bits, padded with 4 leading zeros to 25 bytes
    covered = (_bits(even, 128, 0, 114) << 82) | _bits(odd, 128, 0, 82)
    if pyrtcm.calc_crc24q(covered.to_bytes(25, "big")) != _bits(odd, 128, 82, 24):
        return None, "crc"
    return (_bits(even, 128, 2, 112) << 16) | _bits(odd, 128, 2, 16), ""


def decode_word(word: int) -> tuple[int, dict[str, float]]:
    """(word type, fields) of a 128-bit I/NAV word; fields only for types 1-5."""
    word_type = _bits(word, 128, 0, 6)
    out: dict[str, float] = {}
    pos = 6
    for name, bits, signed, exp, semicircles, mult in INAV_FIELDS.get(word_type, ()):
        value = float(_bits(word, 128, pos, bits, signed)) * mult
        pos += bits
        if exp:
            value = math.ldexp(value, exp)
        if semicircles:
            value *= GAL_PI
        out[name] = value
    return word_type, out


@dataclass
class InavAssembler:
    """Collects word types 1-5 per satellite; emits an ephemeris when types 1-4 share an IODnav
    and a type 5 (BGD, health, week) has been seen."""

    _words: dict[int, dict[int, dict[str, float]]] = field(default_factory=dict)
    _emitted: dict[int, tuple[int, float]] = field(default_factory=dict)

    def add(self, prn: int, word: int) -> GpsEphemeris | None:
        word_type, fields = decode_word(word)
        if word_type not in INAV_FIELDS:
            return None
        words = self._words.setdefault(prn, {})
        words[word_type] = fields
        if not all(t in words for t in (1, 2, 3, 4, 5)):
            return None
        iod = {int(words[t]["iodnav"]) for t in (1, 2, 3, 4)}
        if len(iod) != 1:
            return None
        w1, w2, w3, w4, w5 = (words[t] for t in (1, 2, 3, 4, 5))
        key = (iod.pop(), w1["toe_s"])
        if self._emitted.get(prn) == key:
            return None
        self._emitted[prn] = key
        week = int(w5["wn"]) + GST_WEEK_OFFSET
        # WN/TOW of word 5 are its own transmission; toe may sit in the week before or after
        toe_week = week - 1 if w1["toe_s"] - w5["tow_s"] > 302400 else (
            week + 1 if w1["toe_s"] - w5["tow_s"] < -302400 else week)
        sisa = sisa_m(int(w3["sisa"]))
        health = int(w5["e1b_hs"]) << 1 | int(w5["e1b_dvs"])
        return GpsEphemeris(
            prn=prn, week=toe_week, toe_s=w1["toe_s"], toc_s=w4["toc_s"], sqrt_a_sqrtm=w1["sqrt_a_sqrtm"],
            eccentricity=w1["eccentricity"], i0_rad=w2["i0_rad"], omega0_rad=w2["omega0_rad"],
            omega_rad=w2["omega_rad"], m0_rad=w1["m0_rad"], delta_n_radps=w3["delta_n_radps"],
            idot_radps=w2["idot_radps"], omega_dot_radps=w3["omega_dot_radps"], cuc_rad=w3["cuc_rad"],
            cus_rad=w3["cus_rad"], crc_m=w3["crc_m"], crs_m=w3["crs_m"], cic_rad=w4["cic_rad"],
            cis_rad=w4["cis_rad"], af0_s=w4["af0_s"], af1_sps=w4["af1_sps"], af2_sps2=w4["af2_sps2"],
            tgd_s=w5["bgd_e1e5b_s"], iode=int(w1["iodnav"]), iodc=-1, health=health,
            ura_m=sisa if math.isfinite(sisa) else 6.0, fit_interval_h=4.0, transmission_tow_s=w5["tow_s"],
            system=GnssSystem.GALILEO)
