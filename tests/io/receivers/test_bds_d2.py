"""BeiDou D2 (GEO) ephemerides from u-blox RXM-SFRBX, without a real D2 capture.

No capture at hand holds D2 pages (walk_0827's BeiDou are MEO/IGSO on D1), so the pages are
built here from the real GEO ephemerides of static_pair's RINEX navigation file: each field
quantised to its ICD scale, laid out in the order of BDS-SIS-ICD B1I 3.0 figure 5-16 as a
sequence of (field, bits) that fill 22 information bits per word (not the decoder's absolute
offsets), BCH(15,11) parity added per word, packed into pyubx2 RXM-SFRBX messages and sent
through the UbxDecoder. Checked: page assembly, the fields split over pages, signs and scales,
the decoder's routing of GEOs to D2, and the GEO orbit from the decoded set (against the RINEX
set's). Not checked: that a real receiver's D2 pages look like this (no real data).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pyubx2 import GET, UBXMessage, UBXReader

from insgps_ros.io.receivers import bds_d2
from insgps_ros.io.receivers.ubx import UbxDecoder
from insgps_ros.io.rinex import read_nav_file
from insgps_ros.nav.gnss.ephemeris import satellite_state
from insgps_ros.nav.gnss.types import GnssSystem, GpsEphemeris

NAV = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "static_pair" / "base.nav"
PI = 3.1415926535898

# (value of the RINEX set, total bits, signed, scale exponent, semicircles)
def _fields(e: GpsEphemeris) -> dict[str, tuple[float, int, bool, int, bool]]:
    return {
        "sath1": (e.health & 1, 1, False, 0, False), "aodc": (e.iodc, 5, False, 0, False),
        "urai": (0, 4, False, 0, False), "week": (e.week, 13, False, 0, False),
        "toc": (e.toc_s, 17, False, 3, False), "tgd1": (e.tgd_s * 1e10, 10, True, 0, False),
        "tgd2": (0, 10, True, 0, False), "a0": (e.af0_s, 24, True, -33, False),
        "a1": (e.af1_sps, 22, True, -50, False), "a2": (e.af2_sps2, 11, True, -66, False),
        "aode": (e.iode, 5, False, 0, False), "delta_n": (e.delta_n_radps, 16, True, -43, True),
        "cuc": (e.cuc_rad, 18, True, -31, False), "m0": (e.m0_rad, 32, True, -31, True),
        "cus": (e.cus_rad, 18, True, -31, False), "e": (e.eccentricity, 32, False, -33, False),
        "sqrt_a": (e.sqrt_a_sqrtm, 32, False, -19, False), "cic": (e.cic_rad, 18, True, -31, False),
        "cis": (e.cis_rad, 18, True, -31, False), "toe": (e.toe_s, 17, False, 3, False),
        "i0": (e.i0_rad, 32, True, -31, True), "crc": (e.crc_m, 18, True, -6, False),
        "crs": (e.crs_m, 18, True, -6, False), "omega_dot": (e.omega_dot_radps, 24, True, -43, True),
        "omega0": (e.omega0_rad, 32, True, -31, True), "omega": (e.omega_rad, 32, True, -31, True),
        "idot": (e.idot_radps, 14, True, -43, True),
    }


# ICD figure 5-16: after SOW (LSB 12) and Pnum (4) of word 2, the fields of each page in order
# (None: reserved bits), most significant bits first where a field continues on the next page
PAGE_LAYOUT: dict[int, list[tuple[str | None, int]]] = {
    1: [("sath1", 1), ("aodc", 5), ("urai", 4), ("week", 13), ("toc", 17), ("tgd1", 10), ("tgd2", 10)],
    3: [(None, 6), (None, 22), (None, 10), ("a0", 24), ("a1", 4)],
    4: [("a1", 18), ("a2", 11), ("aode", 5), ("delta_n", 16), ("cuc", 14)],
    5: [("cuc", 4), ("m0", 32), ("cus", 18), ("e", 10)],
    6: [("e", 22), ("sqrt_a", 32), ("cic", 10)],
    7: [("cic", 8), ("cis", 18), ("toe", 17), ("i0", 21)],
    8: [("i0", 11), ("crc", 18), ("crs", 18), ("omega_dot", 19)],
    9: [("omega_dot", 5), ("omega0", 32), ("omega", 27)],
    10: [("omega", 5), ("idot", 14)],
}


def _bch_parity(info11: int) -> int:
    reg = info11 << 4
    for bit in range(14, 3, -1):
        if reg >> bit & 1:
            reg ^= 0b10011 << (bit - 4)
    return reg


def _raw(value: float, bits: int, signed: bool, exp: int, semicircles: bool) -> int:
    n = round(math.ldexp(value / PI if semicircles else value, -exp))
    assert (-(1 << (bits - 1)) <= n < 1 << (bits - 1)) if signed else 0 <= n < 1 << bits, (value, bits)
    return n & ((1 << bits) - 1)


def d2_pages(e: GpsEphemeris, sow1: int) -> list[tuple[int, list[int]]]:
    """(page number, 10 words of 30 bits) of subframe 1 pages 1, 3-10 for the set ``e``."""
    fields = _fields(e)
    left = {name: spec[1] for name, spec in fields.items()}    # bits of each field still to send
    raws = {name: _raw(*spec) for name, spec in fields.items()}
    out = []
    for pnum, layout in PAGE_LAYOUT.items():
        sow = sow1 + 3 * (pnum - 1)
        info = [sow & 0xFFF, pnum]
        widths = [12, 4]
        for name, bits in layout:
            if name is None:
                info.append(0)
            else:
                left[name] -= bits
                info.append(raws[name] >> left[name] & ((1 << bits) - 1))
            widths.append(bits)
        stream = 0
        for v, w in zip(info, widths, strict=True):
            stream = stream << w | v
        total = sum(widths)
        assert total <= 9 * 22
        stream <<= 9 * 22 - total                            # reserved to the end of word 10
        # word 1: preamble (11), reserved (4), FraID 1 (3), SOW MSB (8), parity over the last 11
        w1_info = 0x712 << 19 | 1 << 12 | ((sow >> 12) & 0xFF) << 4
        word1 = w1_info | _bch_parity((w1_info >> 4) & 0x7FF)
        words = [word1]
        for i in range(9):
            info22 = stream >> (22 * (8 - i)) & ((1 << 22) - 1)
            hi, lo = info22 >> 11, info22 & 0x7FF
            words.append(hi << 19 | lo << 8 | _bch_parity(hi) << 4 | _bch_parity(lo))
        out.append((pnum, words))
    assert all(v == 0 for v in left.values()), left
    return out


def _sfrbx(prn: int, words: list[int], sig_id: int = 1) -> object:
    """RXM-SFRBX as a u-blox F9/X20 sends a GEO's page: sigId 1 (B1I D2) or 10 (B3I D2); an M8
    has no sigId (0)."""
    msg = UBXMessage("RXM", "RXM-SFRBX", GET, gnssId=3, svId=prn, sigId=sig_id, numWords=10, version=2,
                     **{f"dwrd_{i + 1:02d}": w for i, w in enumerate(words)})
    return UBXReader.parse(msg.serialize())


@pytest.fixture(scope="module")
def geo_sets() -> list[GpsEphemeris]:
    if not NAV.is_file():
        pytest.skip(f"{NAV} is absent")
    sets = [e for e in read_nav_file(NAV).all_ephemerides
            if e.system is GnssSystem.BEIDOU and isinstance(e, GpsEphemeris) and e.beidou_geo]
    assert len({e.prn for e in sets}) >= 8      # C01-C05, C59, C60, C62
    return sets


def test_d2_pages_from_real_geo_sets_decode_to_the_same_orbit(geo_sets: list[GpsEphemeris]) -> None:
    for k, eph in enumerate(geo_sets):
        decoder = UbxDecoder(receiver_id="t", reference_gps_ns=eph.toe_gps_ns)
        sow1 = int(eph.toe_s) + 30                      # sent after its toe, as a GEO does
        out = []
        sig_id = (1, 10, 0)[k % 3]                      # B1I D2, B3I D2, M8 without sigId
        for _pnum, words in d2_pages(eph, sow1):
            out += decoder.decode(_sfrbx(eph.prn, words, sig_id))
        assert len(out) == 1, (eph.prn, out, decoder.skipped)
        got = out[0]
        assert isinstance(got, GpsEphemeris) and got.system is GnssSystem.BEIDOU and got.beidou_geo
        assert (got.prn, got.week, got.toe_s, got.toc_s, got.iode, got.iodc) == (
            eph.prn, eph.week, eph.toe_s, eph.toc_s, eph.iode, eph.iodc)
        for name, lsb in (("sqrt_a_sqrtm", 2**-19), ("eccentricity", 2**-33), ("af0_s", 2**-33),
                          ("af1_sps", 2**-50), ("crc_m", 2**-6), ("crs_m", 2**-6), ("cuc_rad", 2**-31),
                          ("cic_rad", 2**-31), ("i0_rad", PI * 2**-31), ("omega_rad", PI * 2**-31),
                          ("omega0_rad", PI * 2**-31), ("omega_dot_radps", PI * 2**-43),
                          ("idot_radps", PI * 2**-43), ("tgd_s", 1e-10)):
            assert abs(getattr(got, name) - getattr(eph, name)) <= lsb, (eph.prn, name)
        for dt_s in (0, 1800, 3600):
            t = eph.toe_gps_ns + dt_s * 10**9
            a, b = satellite_state(got, t), satellite_state(eph, t)
            # the RINEX values are the broadcast ones printed to 12 digits: 0.04 mm measured
            assert float(((a.pos_e - b.pos_e) ** 2).sum()) ** 0.5 < 1e-3, (eph.prn, dt_s)
            assert abs(a.clock_bias_s - b.clock_bias_s) < 1e-13


def test_d2_page_sets_that_do_not_belong_together_give_nothing(geo_sets: list[GpsEphemeris]) -> None:
    eph = geo_sets[0]
    pages = d2_pages(eph, int(eph.toe_s) + 30)
    decoder = UbxDecoder(receiver_id="t", reference_gps_ns=eph.toe_gps_ns)
    # a page of the next cycle (SOW 30 s later) among this cycle's pages: no ephemeris
    late = d2_pages(eph, int(eph.toe_s) + 60)
    mixed = [*pages[:4], late[4], *pages[5:]]
    assert [r for _, w in mixed for r in decoder.decode(_sfrbx(eph.prn, w))] == []
    # a flipped bit fails the parity and is counted; the complete cycle then decodes once
    bad = list(pages[2][1])
    bad[5] ^= 1 << 12
    assert decoder.decode(_sfrbx(eph.prn, bad)) == []
    assert sum(v for k, v in decoder.skipped.items() if k.startswith("sfrbx_beidou_parity")) == 1
    out = [r for _, w in pages for r in decoder.decode(_sfrbx(eph.prn, w))]
    assert len(out) == 1
    assert [r for _, w in pages for r in decoder.decode(_sfrbx(eph.prn, w))] == []   # same set again


def test_d2_layout_fills_every_field() -> None:
    widths: dict[str, int] = {}
    for layout in PAGE_LAYOUT.values():
        for name, bits in layout:
            if name is not None:
                widths[name] = widths.get(name, 0) + bits
    decoder_widths = {name: sum(p[2] for p in parts) for name, (parts, *_) in bds_d2.D2_FIELDS.items()}
    assert widths == decoder_widths
