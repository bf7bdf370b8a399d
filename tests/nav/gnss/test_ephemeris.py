"""Broadcast orbit and clock (IS-GPS-200) against numbers from outside the project.

- An independent IS-GPS-200 implementation: github.com/szymon2024/gps-labs, gps_lab02/GpsSatPos.hs
  (ephemeris ``ephExample`` of G04 on 2024-03-07, evaluated at week 2304, tow 424830 s; its
  printed result to 1e-9 m).
- A published example: the ASCE manual appendix example used by georinex's test_kepler.py
  (GPS week 910, toe 410400 s, t = 403272.93 s), given to 9 significant digits.
- Real broadcast data: consecutive ephemerides of one satellite in rinex/ab422100.18n (a day of
  RINEX 2 broadcast navigation) agree midway between their toe: the control segment fitted each
  to the same true orbit, so a wrong harmonic or rate term would show as a disagreement.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gnss.ephemeris import (
    EphemerisStore,
    SelectionPolicy,
    satellite_state,
    solve_kepler,
    transmission_gps_ns,
)
from insgps_ros.nav.gnss.types import GpsEphemeris
from insgps_ros.nav.gpstime import NS_PER_S, NS_PER_WEEK, from_week_tow

GPS_LABS_G04 = GpsEphemeris(
    prn=4, week=2304, toe_s=424800.0, toc_s=424800.0, sqrt_a_sqrtm=5153.71900558,
    eccentricity=1.61300709005e-2, i0_rad=0.967821256634, omega0_rad=-2.84371723002,
    omega_rad=-1.2251476939, m0_rad=-2.23037324521, delta_n_radps=4.12374319903e-9,
    idot_radps=2.60367988229e-10, omega_dot_radps=-7.73246494535e-9, cuc_rad=7.25500285625e-6,
    cus_rad=8.00378620625e-6, crc_m=226.75, crs_m=134.75, cic_rad=7.07805156708e-8,
    cis_rad=2.6635825634e-7, af0_s=0.0, af1_sps=0.0, af2_sps2=0.0, tgd_s=0.0, iode=0, iodc=0)

ASCE_EXAMPLE = GpsEphemeris(
    prn=1, week=910, toe_s=410400.0, toc_s=410400.0, sqrt_a_sqrtm=5.15353571e3,
    eccentricity=4.27323824e-3, i0_rad=0.97477102, omega0_rad=2.29116688, omega_rad=-0.88396725,
    m0_rad=2.24295542, delta_n_radps=4.3123e-9, idot_radps=-4.23946e-10,
    omega_dot_radps=-8.025691e-9, cuc_rad=-6.60121440e-6, cus_rad=5.31412661e-6, crc_m=282.28125,
    crs_m=-132.71875, cic_rad=9.8720193e-8, cis_rad=-3.9115548e-8, af0_s=0.0, af1_sps=0.0,
    af2_sps2=0.0, tgd_s=0.0, iode=0, iodc=0)

POLICY = SelectionPolicy(use_unhealthy=False, fit_margin_s=0.0, realtime=False)


def test_position_matches_independent_implementation() -> None:
    state = satellite_state(GPS_LABS_G04, from_week_tow(2304, 424830.0))
    expected = np.array([22151566.575334515, 13275548.286060918, 7260529.645377433])
    np.testing.assert_allclose(state.pos_e, expected, rtol=0, atol=1e-6)


def test_position_matches_published_example() -> None:
    state = satellite_state(ASCE_EXAMPLE, from_week_tow(910, 4.03272930e5))
    expected = np.array([-5.67841101e6, -2.49239629e7, 7.05651887e6])
    # the example prints inputs and result to 9 digits: agreement to the last digit (~0.5 m)
    np.testing.assert_allclose(state.pos_e, expected, rtol=0, atol=0.5)


@pytest.mark.parametrize("dt_s", [-7200.0, -10.0, 0.0, 3.0, 5000.0])
def test_velocity_is_the_derivative_of_position(dt_s: float) -> None:
    t = GPS_LABS_G04.toe_gps_ns + round(dt_s * NS_PER_S)
    h_ns = 10_000_000     # 10 ms central difference: truncation error ~1e-7 m/s
    numeric = (satellite_state(GPS_LABS_G04, t + h_ns).pos_e
               - satellite_state(GPS_LABS_G04, t - h_ns).pos_e) / (2 * h_ns / NS_PER_S)
    np.testing.assert_allclose(satellite_state(GPS_LABS_G04, t).vel_e, numeric, rtol=0, atol=1e-5)


def test_clock_polynomial_relativity_and_tgd() -> None:
    eph = dataclasses.replace(GPS_LABS_G04, af0_s=1.0e-4, af1_sps=-2.0e-11, af2_sps2=1.0e-18,
                              tgd_s=-1.1e-8, toc_s=424800.0 - 16.0)
    t = from_week_tow(2304, 424830.0)
    state = satellite_state(eph, t)
    tc = 46.0
    e_k = solve_kepler(eph.m0_rad + (math.sqrt(3.986005e14 / eph.sqrt_a_sqrtm**6) + eph.delta_n_radps) * 30.0,
                       eph.eccentricity)
    rel = -4.442807633e-10 * eph.eccentricity * eph.sqrt_a_sqrtm * math.sin(e_k)
    assert abs(rel) > 1e-9      # the relativistic term matters (tens of ns at e = 0.016)
    expected = 1.0e-4 - 2.0e-11 * tc + 1.0e-18 * tc**2 + rel + 1.1e-8
    assert state.clock_bias_s == pytest.approx(expected, abs=1e-15)
    no_tgd = satellite_state(eph, t, apply_tgd=False)
    assert no_tgd.clock_bias_s - state.clock_bias_s == pytest.approx(-1.1e-8, abs=1e-18)
    h_ns = 1_000_000
    numeric_drift = (satellite_state(eph, t + h_ns).clock_bias_s
                     - satellite_state(eph, t - h_ns).clock_bias_s) / (2 * h_ns / NS_PER_S)
    assert state.clock_drift_sps == pytest.approx(numeric_drift, abs=1e-15)


def test_transmission_time_removes_the_satellite_clock() -> None:
    eph = dataclasses.replace(GPS_LABS_G04, af0_s=5.0e-4, af1_sps=1.0e-11)
    t_gps = from_week_tow(2304, 424830.0)
    bias = satellite_state(eph, t_gps).clock_bias_s
    sv_time = t_gps + round(bias * NS_PER_S)
    assert abs(transmission_gps_ns(eph, sv_time) - t_gps) <= 1


def test_week_crossover_and_rollover() -> None:
    """A toe at the start of a week evaluated in the last seconds of the previous week, and a record
    that carries the week of transmission instead of the week of toe (IS-GPS-200 tk fold)."""
    eph = dataclasses.replace(GPS_LABS_G04, week=2305, toe_s=0.0, toc_s=0.0)
    t = from_week_tow(2304, 604800.0 - 30.0)
    a = satellite_state(eph, t)
    wrong_week = dataclasses.replace(eph, week=2304)     # toe_gps_ns a week early
    b = satellite_state(wrong_week, t)
    np.testing.assert_allclose(a.pos_e, b.pos_e, atol=1e-6)
    assert eph.toe_gps_ns - t == 30 * NS_PER_S
    assert wrong_week.toe_gps_ns == eph.toe_gps_ns - NS_PER_WEEK


def test_store_selection_rules() -> None:
    base = GPS_LABS_G04
    t_base = base.toe_gps_ns
    e0 = dataclasses.replace(base, iode=10, iodc=10, transmission_tow_s=base.toe_s - 7200)
    e1 = dataclasses.replace(base, toe_s=base.toe_s + 7200, toc_s=base.toc_s + 7200, iode=11, iodc=11,
                             transmission_tow_s=base.toe_s)
    sick = dataclasses.replace(base, toe_s=base.toe_s + 3600, toc_s=base.toc_s + 3600, iode=12, iodc=12,
                               health=1)
    mismatch = dataclasses.replace(base, iode=13, iodc=14)
    store = EphemerisStore(POLICY, [e0, e1, sick, mismatch, e0])
    assert store.rejected == {"IODE/IODC mismatch": 1, "duplicate": 1}
    assert store.select(4, t_base + 1000 * NS_PER_S) is e0
    assert store.select(4, t_base + 3601 * NS_PER_S) is e1        # nearer toe, the unhealthy one skipped
    assert store.select(4, t_base - 7201 * NS_PER_S) is None       # outside the 4 h fit interval
    assert store.select(4, t_base + (7200 + 7201) * NS_PER_S) is None
    assert store.select(5, t_base) is None
    realtime = EphemerisStore(dataclasses.replace(POLICY, realtime=True), [e0, e1])
    # at toe(e1) - 100 s e1 has not been broadcast yet (transmitted from toe(e0) on)... it has
    assert realtime.select(4, t_base + 7100 * NS_PER_S) is e1
    late = dataclasses.replace(e1, transmission_tow_s=base.toe_s + 7200)
    realtime = EphemerisStore(dataclasses.replace(POLICY, realtime=True), [e0, late])
    assert realtime.select(4, t_base + 7100 * NS_PER_S) is e0
    lenient = EphemerisStore(dataclasses.replace(POLICY, use_unhealthy=True), [e0, e1, sick])
    assert lenient.select(4, t_base + 3601 * NS_PER_S) is sick
    assert store.by_iode(4, 10, t_base + 3601 * NS_PER_S) is e0
    assert store.by_iode(4, 13, t_base) is None


def test_invalid_orbit_is_refused() -> None:
    bad = dataclasses.replace(GPS_LABS_G04, eccentricity=1.2)
    with pytest.raises(NavError, match="invalid orbit"):
        satellite_state(bad, GPS_LABS_G04.toe_gps_ns)
    store = EphemerisStore(POLICY, [bad])
    assert store.rejected["invalid orbit"] == 1 and len(store) == 0


def test_consecutive_broadcast_ephemerides_agree(shared_data) -> None:  # type: ignore[no-untyped-def]
    rinex = pytest.importorskip("insgps_ros.io.rinex")
    ephs = rinex.read_nav(shared_data / "rinex" / "ab422100.18n")
    by_prn: dict[int, list[GpsEphemeris]] = {}
    for e in ephs:
        by_prn.setdefault(e.prn, []).append(e)
    compared = 0
    for sets in by_prn.values():
        sets.sort(key=lambda e: e.toe_gps_ns)
        for a, b in itertools.pairwise(sets):
            if not 0 < b.toe_gps_ns - a.toe_gps_ns <= 7200 * NS_PER_S:
                continue
            mid = (a.toe_gps_ns + b.toe_gps_ns) // 2
            sa, sb = satellite_state(a, mid), satellite_state(b, mid)
            assert np.linalg.norm(sa.pos_e - sb.pos_e) < 5.0          # broadcast fits: ~1 m
            assert np.linalg.norm(sa.vel_e - sb.vel_e) < 5e-3        # ~1 mm/s
            assert abs(sa.clock_bias_s - sb.clock_bias_s) * 299792458.0 < 3.0
            compared += 1
    assert compared >= 100
