"""BeiDou D1 navigation message from u-blox RXM-SFRBX (walk_0827 holds B3I D1 subframes of 8
MEO satellites): BCH parity, field layout, the ephemerides against real B3I pseudoranges at the
receiver's RTK positions, and the walk's G+E+C SPP against that RTK (issue 13 acceptance)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pyubx2 import UBXReader

from insgps_ros.io.receivers import bds_d1
from insgps_ros.io.receivers.ubx import UbxDecoder
from insgps_ros.nav import earth
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gnss import batch
from insgps_ros.nav.gnss.ephemeris import EphemerisStore, for_signal
from insgps_ros.nav.gnss.solutions import single_point_position
from insgps_ros.nav.gnss.types import SPEED_OF_LIGHT_MPS, GnssSystem, GpsEphemeris, ObservationEpoch
from insgps_ros.params.gnss import load_gnss_settings
from tests.io.receivers.test_walk_solutions import POS_FILE, receiver_rtk

# the walk's receiver tracks B3I (RAWX sigId 4), not B1I: BeiDou with the B3I signal
B3I = {"signal_beidou": "6I"}


@pytest.fixture(scope="module")
def sfrbx() -> list:  # type: ignore[type-arg]
    """The BeiDou B3I D1 RXM-SFRBX messages of the walk, as pyubx2 parses them."""
    from tests.conftest import SHARED_DATA

    path = SHARED_DATA / "imu_gnss" / "walk_0827" / "gnss_1730.ubx"
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    out = []
    with path.open("rb") as fh:
        for _, msg in UBXReader(fh, protfilter=2, quitonerror=0):
            if msg is not None and msg.identity == "RXM-SFRBX" and msg.gnssId == 3 and msg.sigId == 4:
                out.append(msg)
    return out


def _words(msg) -> list[int]:  # type: ignore[no-untyped-def]
    return [int(getattr(msg, f"dwrd_{i:02d}")) for i in range(1, 11)]


def test_every_real_subframe_passes_bch_and_every_flipped_bit_fails(sfrbx: list) -> None:  # type: ignore[type-arg]
    msgs = sfrbx
    assert len(msgs) == 153
    for msg in msgs:
        sub, why = bds_d1.subframe_bits(_words(msg))
        assert sub is not None and why == ""
    words = _words(msgs[0])
    for w in range(10):
        for bit in (0, 5, 12, 20, 26, 29) if w else (0, 5, 10, 25):   # word 1: rev bits unprotected
            bad = list(words)
            bad[w] ^= 1 << bit
            sub, why = bds_d1.subframe_bits(bad)
            assert sub is None and why in (f"parity word {w + 1}", "preamble"), (w, bit, why)
    assert bds_d1.subframe_bits(words[:9]) == (None, "short")


def test_walk_d1_ephemerides(walk_decoded) -> None:  # type: ignore[no-untyped-def]
    records, decoder = walk_decoded
    bds = [r for r in records if isinstance(r, GpsEphemeris) and r.system is GnssSystem.BEIDOU]
    assert sorted(e.sat_id for e in bds) == ["C11", "C21", "C22", "C34", "C42", "C43", "C44", "C50"]
    for e in bds:
        # BDS-3 MEO: a = 27 906 km; BDT week 1025 = GPS week 2381; toe 17:00 BDT, sent from 17:30:30
        assert 5282.5 < e.sqrt_a_sqrtm < 5282.7 and e.eccentricity < 0.003
        assert (e.week, e.toe_s, e.toc_s, e.transmission_tow_s) == (1025, 406800.0, 406800.0, 408630.0)
        assert abs(e.tgd_s) < 5e-8 and e.ura_m == 2.4
        assert e.toe_gps_ns == ((1025 + 1356) * 604800 + 406800 + 14) * 10**9
    assert {e.sat_id for e in bds if e.health} == {"C50"}         # SatH1 = 1
    assert not any(k.startswith("sfrbx_beidou") for k in decoder.skipped())


def test_d1_orbits_and_clocks_against_real_b3i_pseudoranges(walk_decoded) -> None:  # type: ignore[no-untyped-def]
    """At the receiver's RTK positions, B3I pseudorange minus range and satellite clock leaves the
    receiver's BeiDou clock plus the atmosphere (tens of metres, common): a wrong scale, sign, week
    or the 14 s of BDT would leave kilometres."""
    if not POS_FILE.is_file():
        pytest.skip(f"{POS_FILE} is absent")
    records, _ = walk_decoded
    settings = load_gnss_settings(overrides=B3I)
    bds = [r for r in records if isinstance(r, GpsEphemeris) and r.system is GnssSystem.BEIDOU]
    store = EphemerisStore(settings.ephemeris, bds)
    reference = receiver_rtk(POS_FILE, records)
    keys = np.array(sorted(reference))
    spreads = []
    for epoch in [r for r in records if isinstance(r, ObservationEpoch)][::60]:
        truth = reference[int(keys[int(np.argmin(np.abs(keys - epoch.gps_ns)))])]
        sats = [(p, store.select(p, epoch.gps_ns, GnssSystem.BEIDOU), o.pseudorange_m)
                for p, o in epoch.signals(GnssSystem.BEIDOU, "6I").items()]
        sats = [(p, for_signal(e, "6I"), pr) for p, e, pr in sats
                if e is not None and batch.pseudorange_plausible(pr)]
        assert len(sats) >= 5
        tx = batch.transmissions_from_pseudoranges([f"C{p:02d}" for p, _, _ in sats], [e for _, e, _ in sats],
                                                   epoch.gps_ns, [pr for _, _, pr in sats])
        geo = batch.geometric_ranges(tx.states.pos_e, truth)
        residual = np.array([pr for _, _, pr in sats]) - (
            geo.range_m - SPEED_OF_LIGHT_MPS * tx.states.clock_bias_s)
        spreads.append(float(np.ptp(residual - np.median(residual))))
    assert max(spreads) < 40.0, spreads


def test_b3i_users_apply_no_group_delay(walk_decoded) -> None:  # type: ignore[no-untyped-def]
    records, _ = walk_decoded
    e = next(r for r in records if isinstance(r, GpsEphemeris) and r.sat_id == "C21")
    assert e.tgd_s == pytest.approx(13.3e-9)
    b3i = for_signal(e, "6I")
    assert b3i.tgd_s == 0.0 and for_signal(e, "6I") is b3i          # cached: one object per set
    assert for_signal(e, "2I") is e


def test_walk_gps_galileo_beidou_spp_every_epoch_within_a_metre(walk_decoded) -> None:  # type: ignore[no-untyped-def]
    """Issue 13 acceptance: walk_0827 UBX alone, G+E+C: all 536 epochs, bias-removed horizontal
    RMS <= 1.0 m against the receiver's RTK (G+E before BeiDou: 1.09 m). The shipped config as it
    is: its BeiDou preference "6I,2I" finds the B3I this receiver tracks."""
    if not POS_FILE.is_file():
        pytest.skip(f"{POS_FILE} is absent")
    records, _ = walk_decoded
    settings = load_gnss_settings()
    assert [s.system.rinex_letter for s in settings.solver.systems()] == ["G", "E", "C"]
    store = EphemerisStore(settings.ephemeris, [r for r in records if isinstance(r, GpsEphemeris)])
    reference = receiver_rtk(POS_FILE, records)
    keys = np.array(sorted(reference))
    errors, failed, with_bds = [], 0, 0
    for epoch in [r for r in records if isinstance(r, ObservationEpoch)]:
        try:
            sol = single_point_position(epoch, store, settings.solver)
        except NavError:
            failed += 1
            continue
        with_bds += any(k.startswith("C") for k in sol.prns)
        k = int(np.argmin(np.abs(keys - sol.gps_ns)))
        if abs(int(keys[k]) - sol.gps_ns) > 2_000_000:
            continue
        truth = reference[int(keys[k])]
        lat, lon, _ = earth.ecef_to_geodetic(truth)
        errors.append(earth.dcm_e_l(lat, lon).T @ (sol.pos_e - truth))
    assert failed == 0 and with_bds == 536
    enu = np.array(errors)
    assert len(enu) > 500
    horizontal = math.sqrt(float(np.mean(np.sum((enu[:, :2] - enu[:, :2].mean(axis=0)) ** 2, axis=1))))
    assert horizontal <= 1.0, horizontal


def test_decoder_counts_bad_beidou_subframes(sfrbx: list) -> None:  # type: ignore[type-arg]
    """A flipped bit or a wrong preamble is counted by reason, the good subframes around it still
    give their ephemeris, and subframes out of sequence (SOW not 6 s apart) give none."""
    from pyubx2 import UBXMessage

    sat = [m for m in sfrbx if m.svId == 21]
    decoder = UbxDecoder(receiver_id="t", reference_gps_ns=((2381 * 604800) + 408644) * 10**9)

    def frame(m, words):  # type: ignore[no-untyped-def]
        fields = {f"dwrd_{i:02d}": w for i, w in enumerate(words, start=1)}
        return UBXMessage("RXM", "RXM-SFRBX", 0, gnssId=3, svId=m.svId, sigId=4, freqId=0, numWords=10,
                          chn=m.chn, version=2, **fields)

    out = []
    for j, m in enumerate(sat):
        words = _words(m)
        if j == 0:
            words[4] ^= 1 << 9
        if j == 1:
            words[0] ^= 1 << 28            # preamble
        out += decoder.decode(frame(m, words))
    assert decoder.skipped["sfrbx_beidou_parity_word_5"] == 1
    assert decoder.skipped["sfrbx_beidou_preamble"] == 1
    assert [e.sat_id for e in out if isinstance(e, GpsEphemeris)] == ["C21"]
    shuffled = UbxDecoder(receiver_id="t", reference_gps_ns=((2381 * 604800) + 408644) * 10**9)
    got = []
    for m in [sat[2], sat[0], sat[1]] if len(sat) >= 3 else []:
        got += shuffled.decode(frame(m, _words(m)))
    assert not [e for e in got if isinstance(e, GpsEphemeris)]
