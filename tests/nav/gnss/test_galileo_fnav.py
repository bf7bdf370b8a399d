"""Galileo F/NAV records of RINEX 3 navigation (data source bit 1, E5a users): kept apart from the
I/NAV sets, read field by field, and checked against real E5a pseudoranges of the static pair."""

from __future__ import annotations

import math

import numpy as np
import pytest

from insgps_ros.nav import earth
from insgps_ros.nav.gnss import batch
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.propagation import KlobucharCoefficients
from insgps_ros.nav.gnss.solutions import _atmosphere_m
from insgps_ros.nav.gnss.types import SPEED_OF_LIGHT_MPS, GnssSystem

from . import helpers


def _nav():  # type: ignore[no-untyped-def]
    if not helpers.STATIC_PAIR.is_dir():
        pytest.skip(f"real data folder {helpers.STATIC_PAIR} is absent")
    from insgps_ros.io.rinex import read_nav_file

    return read_nav_file(helpers.STATIC_PAIR / "base.nav")


def _record_text(sat_id: str, af0: float) -> list[str]:
    lines = (helpers.STATIC_PAIR / "base.nav").read_text().splitlines()
    for i, line in enumerate(lines):
        if line.startswith(sat_id) and float(line[23:42].replace("D", "E")) == af0:
            return lines[i:i + 8]
    raise AssertionError(f"{sat_id} af0 {af0} not in the file")


def test_fnav_records_are_kept_apart_with_the_e5a_clock() -> None:
    nav = _nav()
    assert len(nav.galileo_fnav) == 28 and "GALILEO F/NAV" not in nav.ignored_by_system
    assert all(e.nav_message == "F/NAV" for e in nav.galileo_fnav)
    assert all(e.nav_message == "" for e in nav.all_ephemerides if e.system is GnssSystem.GALILEO)
    inav = {(e.prn, e.iode): e for e in nav.all_ephemerides if e.system is GnssSystem.GALILEO}
    twins = 0
    for f in nav.galileo_fnav:
        text = _record_text(f.sat_id, f.af0_s)
        assert int(float(text[5][23:42].replace("D", "E"))) & 0b111 == 0b010     # data source: F/NAV
        bgd_e5a = float(text[6][42:61].replace("D", "E"))
        assert f.tgd_s == pytest.approx((1575.42 / 1176.45) ** 2 * bgd_e5a, rel=1e-12)
        i = inav.get((f.prn, f.iode))
        if i is not None:              # same IODnav: same orbit, another clock (E1/E5a vs E1/E5b)
            assert (f.sqrt_a_sqrtm, f.m0_rad, f.toe_s) == (i.sqrt_a_sqrtm, i.m0_rad, i.toe_s)
            assert abs(f.af0_s - i.af0_s) < 1e-8
            twins += 1
    assert twins >= 20


def test_fnav_orbits_and_clocks_against_real_e5a_pseudoranges() -> None:
    """E5a (C5Q) pseudoranges at the surveyed rover minus range, F/NAV clock with the E5a group
    delay, Klobuchar scaled to E5a and troposphere: one receiver clock plus metres."""
    from insgps_ros.io.rinex import read_obs

    nav = _nav()
    s = helpers.settings()
    store = EphemerisStore(s.ephemeris, nav.galileo_fnav)
    lat, lon, h = (float(v) for v in (helpers.STATIC_PAIR / "rover_position.txt").read_text().split())
    rover = earth.geodetic_to_ecef(math.radians(lat), math.radians(lon), h)
    assert nav.klobuchar_alpha is not None and nav.klobuchar_beta is not None
    iono = KlobucharCoefficients(nav.klobuchar_alpha, nav.klobuchar_beta)
    spreads = []
    for k, epoch in enumerate(read_obs(helpers.STATIC_PAIR / "rover.obs", systems=(GnssSystem.GALILEO,))):
        if k % 50:
            continue
        rows = [(p, store.select(p, epoch.gps_ns, GnssSystem.GALILEO), o.pseudorange_m)
                for p, o in epoch.signals(GnssSystem.GALILEO, "5Q").items()]
        rows = [r for r in rows if r[1] is not None and batch.pseudorange_plausible(r[2])]
        assert len(rows) >= 5
        tx = batch.transmissions_from_pseudoranges([f"E{p:02d}" for p, _, _ in rows], [e for _, e, _ in rows],
                                                   epoch.gps_ns, [pr for _, _, pr in rows])
        geo = batch.geometric_ranges(tx.states.pos_e, rover)
        site = batch.Site.at(rover)
        el, az = batch.look_angles(site, geo.sat_pos_e)
        ionosphere, troposphere = _atmosphere_m(site, el, az, epoch.gps_ns, s.solver, iono)
        residual = np.array([pr for _, _, pr in rows]) - (
            geo.range_m - SPEED_OF_LIGHT_MPS * tx.states.clock_bias_s
            + ionosphere * (1575.42 / 1176.45) ** 2 + troposphere)
        use = el > math.radians(15)
        spreads.append(float(np.max(np.abs(residual[use] - np.median(residual[use])))))
    assert max(spreads) < 8.0, spreads


def test_fnav_gives_e1_users_the_same_clock_as_inav() -> None:
    """I/NAV (E1/E5b clock, BGD(E1,E5b)) and F/NAV (E1/E5a clock, BGD(E1,E5a)) of one IODnav are
    two references of one satellite clock: for an E1 user (for_signal "1C") they agree to about a
    nanosecond; the F/NAV set's E5a group delay applied to E1 would leave up to ~9 ns (2.7 m)."""
    from insgps_ros.nav.gnss.ephemeris import for_signal, satellite_clock_bias_s

    nav = _nav()
    inav = {(e.prn, e.iode): e for e in nav.all_ephemerides if e.system is GnssSystem.GALILEO}
    right, wrong = [], []
    for f in nav.galileo_fnav:
        i = inav.get((f.prn, f.iode))
        if i is None:
            continue
        t = f.toe_gps_ns
        e1_inav = satellite_clock_bias_s(for_signal(i, "1C"), t)
        right.append(satellite_clock_bias_s(for_signal(f, "1C"), t) - e1_inav)
        wrong.append(satellite_clock_bias_s(f, t) - e1_inav)
        assert for_signal(f, "5Q") is f                                     # E5a: the set as read
        assert for_signal(f, "1C") is for_signal(f, "1C")                   # cached copy
        # an E5b user of the I/NAV set: (f_E1/f_E5b)^2 BGD(E1,E5b)
        assert for_signal(i, "7Q").tgd_s == pytest.approx(i.tgd_s * (1575.42 / 1207.14) ** 2)
    assert len(right) >= 20
    assert max(abs(d) for d in right) < 1.5e-9, right
    assert max(abs(d) for d in wrong) > 4e-9, wrong


def test_store_prefers_the_signals_own_clock_and_falls_back_to_the_other_message() -> None:
    nav = _nav()
    s = helpers.settings()
    inav = [e for e in nav.all_ephemerides if e.system is GnssSystem.GALILEO]
    store = EphemerisStore(s.ephemeris, inav + nav.galileo_fnav)
    alone = (EphemerisStore(s.ephemeris, inav).rejected["duplicate"]
             + EphemerisStore(s.ephemeris, nav.galileo_fnav).rejected["duplicate"])
    assert store.rejected["duplicate"] == alone                # twins of one IODnav both kept
    f = nav.galileo_fnav[0]
    t = f.toe_gps_ns
    e1 = store.select(f.prn, t, GnssSystem.GALILEO, "1C")
    e5a = store.select(f.prn, t, GnssSystem.GALILEO, "5Q")
    assert e5a is not None and e5a.nav_message == "F/NAV"
    if any(e.prn == f.prn for e in inav):
        assert e1 is not None and e1.nav_message == ""
        assert store.select(f.prn, t, GnssSystem.GALILEO) is e1          # no signal: E1 (I/NAV)
    # without I/NAV the F/NAV set serves E1 users (with BGD(E1,E5a) via for_signal), never E5b
    only_fnav = EphemerisStore(s.ephemeris, nav.galileo_fnav)
    got = only_fnav.select(f.prn, t, GnssSystem.GALILEO, "1C")
    assert got is not None and got.nav_message == "F/NAV"
    assert only_fnav.select(f.prn, t, GnssSystem.GALILEO, "7Q") is None


def test_spp_with_galileo_from_fnav_alone_matches_inav() -> None:
    """Galileo E1 SPP of the static pair's rover with the F/NAV sets alone (the right group delay
    for E1) against the same with I/NAV: the positions agree to decimetres."""
    from insgps_ros.io.rinex import read_obs
    from insgps_ros.nav.gnss.solutions import single_point_position

    nav = _nav()
    s = helpers.settings(systems="E", robust_estimator="fde")
    assert nav.klobuchar_alpha is not None and nav.klobuchar_beta is not None
    iono = KlobucharCoefficients(nav.klobuchar_alpha, nav.klobuchar_beta)
    inav = EphemerisStore(s.ephemeris, [e for e in nav.all_ephemerides if e.system is GnssSystem.GALILEO])
    fnav = EphemerisStore(s.ephemeris, nav.galileo_fnav)
    diffs = []
    for k, epoch in enumerate(read_obs(helpers.STATIC_PAIR / "rover.obs", systems=(GnssSystem.GALILEO,))):
        if k % 60:
            continue
        a = single_point_position(epoch, inav, s.solver, iono, with_velocity=False)
        b = single_point_position(epoch, fnav, s.solver, iono, with_velocity=False)
        assert len(b.prns) >= 5
        diffs.append(float(np.linalg.norm(a.pos_e - b.pos_e)))
    assert max(diffs) < 0.5, diffs
