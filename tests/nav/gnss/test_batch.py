"""The vectorized fast path (:mod:`insgps_ros.nav.gnss.batch`) against the scalar reference
functions of ephemeris.py, propagation.py and observables.py, the solvers against golden
outputs of the scalar solvers, and the chi-square threshold against scipy.

Golden file ``data/static_pair_golden.json``: SPP and DGPS of the first 30 static_pair epochs as
the scalar solvers of commit 644858c computed them; regenerate with
``git archive 644858c insgps_ros config | tar -x -C /tmp/old &&
PYTHONPATH=/tmp/old .venv/bin/python tests/nav/gnss/data/make_static_pair_golden.py
../shared/data/static_pair > tests/nav/gnss/data/static_pair_golden.json``.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from insgps_ros.nav.gnss import batch, observables
from insgps_ros.nav.gnss.chi_square import chi2_isf, chi2_sf
from insgps_ros.nav.gnss.double_difference import EpochPair, form_double_differences
from insgps_ros.nav.gnss.ephemeris import satellite_state, transmission_gps_ns
from insgps_ros.nav.gnss.propagation import (
    day_of_year,
    elevation_azimuth,
    elevation_sigma,
    klobuchar_delay_m,
    path_from_pseudorange,
    sagnac_range,
    tropo_delay_m,
)
from insgps_ros.nav.gnss.types import SPEED_OF_LIGHT_MPS
from insgps_ros.nav.gpstime import DEFAULT_LEAP_SECONDS, to_week_tow

from . import helpers
from .test_propagation import ION, RTKLIB_ATMOSPHERE

GOLDEN = Path(__file__).parent / "data" / "static_pair_golden.json"
# the error model of config/gnss.yaml at 644858c (the golden's), the rest as shipped
GOLDEN_CONFIG = {"systems": "G", "pseudorange_sigma_floor_m": 0.1, "pseudorange_sigma_elevation_m": 0.1,
                 "spp_broadcast_sigma_m": 0.0,
                 "spp_ura_scale": 0.0, "spp_ionosphere_residual_fraction": 0.0,
                 "spp_ionosphere_vertical_sigma_without_broadcast_m": 0.0,
                 "spp_troposphere_residual_fraction": 0.0}


def _ephemerides():  # type: ignore[no-untyped-def]
    store, _ = helpers.nav_store()
    return [e for prn in store.prns for e in store.all(prn)]


def test_orbits_and_clocks_equal_the_reference() -> None:
    ephs = _ephemerides()
    orb = batch.OrbitArrays.from_ephemerides(ephs)
    rng = np.random.default_rng(1)
    for _ in range(5):
        t = np.array([e.toe_gps_ns for e in ephs]) + rng.integers(-7200, 7200, len(ephs)) * 10**9 + 123_456
        states = batch.satellite_states(orb, t)
        for i, eph in enumerate(ephs):
            ref = satellite_state(eph, int(t[i]))
            np.testing.assert_allclose(states.pos_e[i], ref.pos_e, rtol=0, atol=1e-6)
            np.testing.assert_allclose(states.vel_e[i], ref.vel_e, rtol=0, atol=1e-9)
            assert states.clock_bias_s[i] == pytest.approx(ref.clock_bias_s, abs=1e-18)
            assert states.clock_drift_sps[i] == pytest.approx(ref.clock_drift_sps, abs=1e-20)
        tx, _ = batch.transmission_times(orb, t)
        assert tx.tolist() == [transmission_gps_ns(e, int(t[i])) for i, e in enumerate(ephs)]


def test_kepler_with_a_start_value_converges_to_the_same_anomaly() -> None:
    m = np.linspace(-3.0, 3.0, 50)
    e = np.full(50, 0.02)
    plain = batch.solve_kepler(m, e)
    np.testing.assert_allclose(plain - e * np.sin(plain), m, atol=1e-13)
    np.testing.assert_allclose(batch.solve_kepler(m, e, plain + 1e-6), plain, atol=1e-14)


def test_geometry_equals_the_reference() -> None:
    ephs = _ephemerides()[:12]
    t_rx = ephs[0].toe_gps_ns + 1800 * 10**9
    rx = helpers.MASTER_POS_E + np.array([120.0, -40.0, 30.0])
    pseudoranges = [2.2e7 + 1.0e5 * i for i in range(len(ephs))]
    tx = batch.transmissions_from_pseudoranges(list(range(len(ephs))), ephs, t_rx, pseudoranges)
    paths = [path_from_pseudorange(e, t_rx, p, rx) for e, p in zip(ephs, pseudoranges, strict=True)]
    np.testing.assert_array_equal(tx.states.gps_ns, [p.tx_gps_ns for p in paths])
    np.testing.assert_allclose(tx.states.pos_e, [p.sat.pos_e for p in paths], rtol=0, atol=1e-6)

    rng, transit = batch.sagnac_ranges(tx.states.pos_e, rx)
    ref = [sagnac_range(p.sat.pos_e, rx) for p in paths]
    np.testing.assert_allclose(rng, [r for r, _ in ref], rtol=0, atol=1e-7)
    np.testing.assert_allclose(transit, [t for _, t in ref], rtol=0, atol=1e-15)
    # one receiver position per row gives the same
    np.testing.assert_allclose(batch.sagnac_ranges(tx.states.pos_e, np.tile(rx, (len(ephs), 1)))[0], rng)

    site = batch.Site.at(rx)
    el, az = batch.look_angles(site, batch.rotate_earth(tx.states.pos_e, transit))
    np.testing.assert_allclose(el, [p.elevation_rad for p in paths], atol=1e-12)
    np.testing.assert_allclose(az, [p.azimuth_rad for p in paths], atol=1e-12)
    centre_el, _ = batch.look_angles(batch.Site.at(np.zeros(3)), tx.states.pos_e)
    assert np.all(centre_el == math.pi / 2)
    assert elevation_azimuth(np.zeros(3), paths[0].sat_pos_e)[0] == math.pi / 2

    geo = batch.geometric_ranges(tx.states.pos_e, rx)
    vel = np.array([3.0, -2.0, 0.5])
    rates, d_pos, d_vel = batch.range_rates(tx.states.pos_e, tx.states.vel_e, rx, vel)
    for i, path in enumerate(paths):
        r, g = observables.geometric_range(path, rx)
        assert geo.range_m[i] == pytest.approx(r, abs=1e-7)
        np.testing.assert_allclose(geo.grad_e[i], g, atol=1e-12)
        rr, dp, dv = observables.range_rate(path, rx, vel)
        assert rates[i] == pytest.approx(rr, abs=1e-9)
        np.testing.assert_allclose(d_pos[i], dp, atol=1e-15)
        np.testing.assert_allclose(d_vel[i], dv, atol=1e-12)


@pytest.mark.parametrize("mapping", ["niell", "cosecant"])
def test_atmosphere_equals_the_reference(mapping: str) -> None:
    el = np.radians([-5.0, 0.0, 2.0, 5.0, 15.0, 45.0, 89.0, 90.0])
    az = np.radians([0.0, 10.0, 100.0, 190.0, 260.0, 300.0, 359.0, 45.0])
    t_ns = helpers.SIM_START_NS + 3 * 3600 * 10**9
    sites = ((35.0, 137.0, 105.0), (-62.0, -70.0, 2500.0), (10.0, 30.0, 0.0), (80.0, 0.0, -50.0))
    for lat_deg, lon_deg, h in sites:
        lat, lon = math.radians(lat_deg), math.radians(lon_deg)
        got = batch.tropo_delays(lat, h, el, 176.4, RTKLIB_ATMOSPHERE, mapping)
        ref = [tropo_delay_m(lat, h, e, 176.4, RTKLIB_ATMOSPHERE, mapping) for e in el]
        np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-14)
        iono = batch.klobuchar_delays(ION, lat, lon, el, az, to_week_tow(t_ns)[1])
        np.testing.assert_allclose(iono, [klobuchar_delay_m(ION, lat, lon, e, a, t_ns)
                                          for e, a in zip(el, az, strict=True)], rtol=1e-13, atol=1e-14)
        if mapping == "niell":
            delay, rate = batch.tropo_delays_with_height_rate(lat, h, el, 176.4, RTKLIB_ATMOSPHERE)
            np.testing.assert_allclose(delay, ref, rtol=1e-13, atol=1e-14)
            numeric = [(tropo_delay_m(lat, h + 1.0, e, 176.4, RTKLIB_ATMOSPHERE)
                        - tropo_delay_m(lat, h - 1.0, e, 176.4, RTKLIB_ATMOSPHERE)) / 2.0 for e in el]
            np.testing.assert_allclose(rate, numeric, rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(batch.elevation_sigmas(el, 0.3, 0.2),
                               [elevation_sigma(e, 0.3, 0.2) for e in el])


def test_double_difference_predictions_equal_a_scalar_reference() -> None:
    """predict_pseudorange / predict_range_rate against the reference models satellite by satellite."""
    from insgps_ros.nav import earth

    s = helpers.settings()
    res, store, _ = helpers.run_sim(helpers.white_noise_simulation(seed=3), 2)
    rem, mas = res.remote[1], res.master[1]
    truth = res.truth.remote_pos_e[1]
    dd = form_double_differences(EpochPair(rem, mas), store, res.master_pos_e, truth + 5.0, s.dd)
    pos, vel = truth + np.array([0.4, -0.3, 0.2]), np.array([7.0, -3.0, 0.2])
    pred, h = dd.predict_pseudorange(pos)
    rate, h_pos, h_vel = dd.predict_range_rate(pos, vel)
    r_obs, m_obs = rem.signals(), mas.signals()

    def single(key: str) -> tuple[float, float]:
        prn = int(key[1:])
        eph = store.select(prn, rem.gps_ns)
        assert eph is not None
        rp = path_from_pseudorange(eph, rem.gps_ns, r_obs[prn].pseudorange_m, truth + 5.0)
        mp = path_from_pseudorange(eph, mas.gps_ns, m_obs[prn].pseudorange_m, res.master_pos_e)
        d = day_of_year(rem.gps_ns, DEFAULT_LEAP_SECONDS)
        lat_r, _, h_r = earth.ecef_to_geodetic(pos)
        lat_m, _, h_m = earth.ecef_to_geodetic(res.master_pos_e)
        remote = (observables.geometric_range(rp, pos)[0] - SPEED_OF_LIGHT_MPS * rp.sat.clock_bias_s
                  + tropo_delay_m(lat_r, h_r, rp.elevation_rad, d, s.dd.atmosphere))
        master = (mp.range_m - SPEED_OF_LIGHT_MPS * mp.sat.clock_bias_s
                  + tropo_delay_m(lat_m, h_m, mp.elevation_rad, d, s.dd.atmosphere))
        r_rate = (observables.range_rate(rp, pos, vel)[0] - observables.range_rate(mp, res.master_pos_e,
                                                                                  np.zeros(3))[0]
                  - SPEED_OF_LIGHT_MPS * (rp.sat.clock_drift_sps - mp.sat.clock_drift_sps))
        return remote - master, r_rate

    ref_pr, ref_rr = single(dd.ref_prn)
    for i, prn in enumerate(dd.pseudorange.prns):
        assert pred[i] == pytest.approx(single(prn)[0] - ref_pr, abs=1e-6)
    assert dd.range_rate is not None
    for i, prn in enumerate(dd.range_rate.prns):
        assert rate[i] == pytest.approx(single(prn)[1] - ref_rr, abs=1e-7)
    # Jacobians against numerical derivatives of the predictions themselves
    for k in range(3):
        d = np.zeros(3)
        d[k] = 0.5
        np.testing.assert_allclose(h[:, k], (dd.predict_pseudorange(pos + d)[0]
                                             - dd.predict_pseudorange(pos - d)[0]), atol=1e-6)
        np.testing.assert_allclose(h_vel[:, k], (dd.predict_range_rate(pos, vel + d)[0]
                                                 - dd.predict_range_rate(pos, vel - d)[0]), atol=1e-9)
    assert np.all(np.isfinite(h_pos))


def test_solvers_reproduce_the_scalar_golden_output() -> None:
    """SPP and DGPS of static_pair: the fast path gives what the scalar solvers gave (< 0.1 mm)."""
    from insgps_ros.io.rinex import read_obs
    from insgps_ros.nav.gnss.pipeline import dgps_solutions, spp_solutions

    golden = json.loads(GOLDEN.read_text())
    s = helpers.settings(**GOLDEN_CONFIG)
    store, iono = helpers.nav_store(s)
    base = np.array([-3817681.1213, 3562839.4311, 3650159.1593])
    n = len(golden["spp"])
    runs = {
        "dgps": dgps_solutions(itertools.islice(read_obs(helpers.STATIC_PAIR / "rover.obs"), n),
                               itertools.islice(read_obs(helpers.STATIC_PAIR / "base.obs"), n), base, store,
                               s.solver, s.dd, iono),
        "spp": spp_solutions(itertools.islice(read_obs(helpers.STATIC_PAIR / "rover.obs"), n), store,
                             s.solver, iono),
    }
    for mode, sols in runs.items():
        got = list(sols)
        assert len(got) == len(golden[mode]) == n
        for sol, ref in zip(got, golden[mode], strict=True):
            assert sol.gps_ns == ref["gps_ns"] and sol.n_satellites == ref["n_satellites"]
            np.testing.assert_allclose(sol.pos_e, ref["pos_e"], rtol=0, atol=1e-4)
            np.testing.assert_allclose(sol.pos_cov_e, ref["pos_cov_e"], rtol=1e-5, atol=1e-9)
            assert sol.vel_e is not None and sol.vel_cov_e is not None
            np.testing.assert_allclose(sol.vel_e, ref["vel_e"], rtol=0, atol=1e-6)
            np.testing.assert_allclose(sol.vel_cov_e, ref["vel_cov_e"], rtol=1e-5, atol=1e-12)


def test_chi_square_threshold_equals_scipy() -> None:
    for p in (1e-9, 1e-6, 1e-3, 0.01, 0.05, 0.5, 0.95):
        for dof in (*range(1, 40), 60, 100, 200):
            assert chi2_isf(p, dof) == pytest.approx(stats.chi2.isf(p, dof), rel=1e-10)
            x = stats.chi2.isf(p, dof)
            assert chi2_sf(x, dof) == pytest.approx(p, rel=1e-9)
    with pytest.raises(ValueError, match="0 < probability < 1"):
        chi2_isf(0.0, 3)
