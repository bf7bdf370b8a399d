"""Galileo I/NAV and BeiDou (MEO, IGSO, GEO) broadcast orbits from RINEX 3 navigation:
fields against georinex, the fast path against the scalar reference, and the orbits, clocks and
time scales against real pseudoranges of the static pair (numbers nobody here wrote)."""

from __future__ import annotations

import itertools
import math
from collections import defaultdict

import numpy as np
import pytest

from insgps_ros.nav import earth
from insgps_ros.nav.gnss import batch
from insgps_ros.nav.gnss.ephemeris import EphemerisStore, satellite_state
from insgps_ros.nav.gnss.solutions import _atmosphere_m
from insgps_ros.nav.gnss.types import SPEED_OF_LIGHT_MPS, GnssSystem, GpsEphemeris

from . import helpers


def _nav():  # type: ignore[no-untyped-def]
    if not helpers.STATIC_PAIR.is_dir():
        pytest.skip(f"real data folder {helpers.STATIC_PAIR} is absent")
    from insgps_ros.io.rinex import read_nav_file

    return read_nav_file(helpers.STATIC_PAIR / "base.nav")


def test_galileo_and_beidou_records_are_read() -> None:
    nav = _nav()
    by_system = defaultdict(list)
    for e in nav.all_ephemerides:
        by_system[e.system].append(e)
    assert len(by_system[GnssSystem.GALILEO]) == 39 and len(by_system[GnssSystem.BEIDOU]) == 32
    assert len(nav.galileo_fnav) == 28            # F/NAV kept apart (tests/nav/gnss/test_galileo_fnav.py)
    assert nav.ephemerides == by_system[GnssSystem.GPS]          # GPS users see what they saw
    c01 = next(e for e in by_system[GnssSystem.BEIDOU] if e.prn == 1)
    assert (c01.week, c01.toe_s, c01.beidou_geo) == (964, 115200.0, True)   # BDT week and seconds
    assert c01.toe_gps_ns == (964 + 1356) * 604800 * 10**9 + (115200 + 14) * 10**9
    assert c01.tgd_s == pytest.approx(-4.9e-9)
    e11 = next(e for e in by_system[GnssSystem.GALILEO] if e.prn == 11)
    assert e11.iode == 63 and e11.week == 2320 and e11.tgd_s == pytest.approx(-1.350417733192e-8)


@pytest.mark.filterwarnings("ignore::FutureWarning")
def test_fields_equal_georinex() -> None:
    georinex = pytest.importorskip("georinex")
    nav = _nav()
    ds = georinex.load(helpers.STATIC_PAIR / "base.nav", use=["E", "C"])
    names = {"sqrt_a_sqrtm": "sqrtA", "eccentricity": "Eccentricity", "m0_rad": "M0", "omega0_rad": "Omega0",
             "i0_rad": "Io", "omega_rad": "omega", "af0_s": "SVclockBias", "toe_s": "Toe", "crs_m": "Crs"}
    checked = 0
    for eph in nav.all_ephemerides:
        if not isinstance(eph, GpsEphemeris) or eph.system is GnssSystem.GPS:
            continue            # GLONASS: tests/nav/gnss/test_glonass.py
        sv = ds.sel(sv=eph.sat_id)
        hits = [i for i, v in enumerate(sv["Toe"].values) if v == eph.toe_s
                and sv["SVclockBias"].values[i] == eph.af0_s]
        if not hits:
            continue
        for ours, theirs in names.items():
            theirs_value = float(sv[theirs].values[hits[0]])
            assert getattr(eph, ours) == pytest.approx(theirs_value, rel=1e-12), (eph.sat_id, ours)
        checked += 1
    assert checked >= 50


def test_fast_path_equals_reference_for_every_system() -> None:
    nav = _nav()
    ephs = [e for e in nav.all_ephemerides if e.system is not GnssSystem.GPS]
    t = np.array([e.toe_gps_ns for e in ephs], dtype=np.int64) + 1234 * 10**9
    states = batch.satellite_states(batch.OrbitArrays.from_ephemerides(ephs), t)
    for i, eph in enumerate(ephs):
        ref = satellite_state(eph, int(t[i]))
        np.testing.assert_allclose(states.pos_e[i], ref.pos_e, rtol=0, atol=1e-6)
        np.testing.assert_allclose(states.vel_e[i], ref.vel_e, rtol=0, atol=1e-4 if eph.beidou_geo else 1e-9)
        assert states.clock_bias_s[i] == pytest.approx(ref.clock_bias_s, abs=1e-17)


def test_vectorized_beidou_geo_is_the_reference_bit_for_bit() -> None:
    """batch.beidou_geo_states (all GEO satellites and instants at once) against the scalar
    reference: the same operations in the same order, so the same doubles (where numpy's sin/cos
    are the C library's, as on the machines this project runs on) and at worst ULPs apart."""
    geo = [e for e in _nav().all_ephemerides if isinstance(e, GpsEphemeris) and e.beidou_geo]
    assert len(geo) >= 5
    rng = np.random.default_rng(3)
    x = np.linspace(-7.0, 7.0, 1001)
    libm = np.sin(x).tolist() == [math.sin(v) for v in x] and np.cos(x).tolist() == [math.cos(v) for v in x]
    for _ in range(20):
        t = np.array([e.toe_gps_ns for e in geo], dtype=np.int64) + rng.integers(-7_200_000_000_000,
                                                                                 7_200_000_000_000, len(geo))
        pos, vel = batch.beidou_geo_states(geo, t)
        for i, eph in enumerate(geo):
            ref = satellite_state(eph, int(t[i]))
            if libm:
                assert pos[i].tolist() == ref.pos_e.tolist() and vel[i].tolist() == ref.vel_e.tolist()
            np.testing.assert_allclose(pos[i], ref.pos_e, rtol=0, atol=1e-7)
            np.testing.assert_allclose(vel[i], ref.vel_e, rtol=0, atol=1e-4)
        states = batch.satellite_states(batch.OrbitArrays.from_ephemerides(geo), t)
        assert states.pos_e.tolist() == pos.tolist() and states.vel_e.tolist() == vel.tolist()


@pytest.mark.parametrize(("system", "signal"), [(GnssSystem.GALILEO, "1C"), (GnssSystem.BEIDOU, "2I")])
def test_orbits_clocks_and_time_scale_against_real_pseudoranges(system: GnssSystem, signal: str) -> None:
    """At the surveyed rover position, pseudorange minus the modelled range, satellite clock,
    Klobuchar and troposphere leaves the receiver clock (common to a system) plus metres: a wrong
    time scale (BDT's 14 s), gravity constant, Earth rate or GEO rotation would leave kilometres."""
    from insgps_ros.io.rinex import read_obs

    nav = _nav()
    s = helpers.settings()
    store = EphemerisStore(s.ephemeris, nav.all_ephemerides)
    lat, lon, h = (float(v) for v in (helpers.STATIC_PAIR / "rover_position.txt").read_text().split())
    rover = earth.geodetic_to_ecef(math.radians(lat), math.radians(lon), h)
    from insgps_ros.nav.gnss.propagation import KlobucharCoefficients

    assert nav.klobuchar_alpha is not None and nav.klobuchar_beta is not None
    iono = KlobucharCoefficients(nav.klobuchar_alpha, nav.klobuchar_beta)
    spreads, geo_seen = [], set()
    for k, epoch in enumerate(read_obs(helpers.STATIC_PAIR / "rover.obs", systems=(system,))):
        if k % 50:
            continue
        sig = epoch.signals(system, signal)
        keys, ephs, prs = [], [], []
        for prn, o in sig.items():
            eph = store.select(prn, epoch.gps_ns, system)
            if eph is not None and batch.pseudorange_plausible(o.pseudorange_m):
                keys.append(prn)
                ephs.append(eph)
                prs.append(o.pseudorange_m)
        assert len(keys) >= 5
        tx = batch.transmissions_from_pseudoranges(keys, ephs, epoch.gps_ns, prs)
        geo = batch.geometric_ranges(tx.states.pos_e, rover)
        site = batch.Site.at(rover)
        el, az = batch.look_angles(site, geo.sat_pos_e)
        ionosphere, troposphere = _atmosphere_m(site, el, az, epoch.gps_ns, s.solver, iono)
        if system is not GnssSystem.GPS:
            ionosphere = ionosphere * (1575.42e6 / sig[keys[0]].frequency_hz) ** 2
        residual = np.array(prs) - (geo.range_m - SPEED_OF_LIGHT_MPS * tx.states.clock_bias_s
                                    + ionosphere + troposphere)
        use = el > math.radians(15)
        residual = residual[use] - np.median(residual[use])
        spreads.append(np.max(np.abs(residual)))
        geo_seen |= {p for p, e, u in zip(keys, ephs, use, strict=True) if u and e.beidou_geo}
    assert max(spreads) < 8.0, spreads
    if system is GnssSystem.BEIDOU:
        assert geo_seen, "no BeiDou GEO satellite checked"


def test_consecutive_galileo_ephemerides_agree_midway() -> None:
    nav = _nav()
    sets: dict[int, list[GpsEphemeris]] = defaultdict(list)
    for e in nav.all_ephemerides:
        if e.system is GnssSystem.GALILEO and e.health == 0:   # E14/E18 (eccentric orbits) are flagged
            sets[e.prn].append(e)
    pairs = 0
    for ephs in sets.values():
        ephs.sort(key=lambda e: e.toe_gps_ns)
        for a, b in itertools.pairwise(ephs):
            if b.toe_gps_ns - a.toe_gps_ns < 600 * 10**9:
                continue
            mid = (a.toe_gps_ns + b.toe_gps_ns) // 2
            assert np.linalg.norm(satellite_state(a, mid).pos_e - satellite_state(b, mid).pos_e) < 5.0
            pairs += 1
    assert pairs >= 5
