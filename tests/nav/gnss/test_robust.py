"""Urban robust estimation (issue 13 item 3): the simulator's reflections, C/N0 weighting, the
MSAC + Tukey M-estimator of SPP against the chi-square FDE alone."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from insgps_ros.nav.gnss import solutions
from insgps_ros.nav.gnss.solutions import cov_enu, single_point_position
from insgps_ros.params.gnss_sim import load_simulation_config
from insgps_ros.params.spec import ConfigError
from tests.nav.gnss import helpers

URBAN = {"nlos_probability_zenith": 0.05, "nlos_probability_horizon": 0.4}


@pytest.fixture(scope="module")
def urban_run():  # type: ignore[no-untyped-def]
    cfg = load_simulation_config(overrides=URBAN)
    return helpers.run_sim(cfg, 120)


def test_simulated_reflections_are_biased_plausible_and_on_a_share_of_the_satellites(urban_run) -> None:  # type: ignore[no-untyped-def]
    res, _, _ = urban_run
    open_sky, _, _ = helpers.run_sim(load_simulation_config(), 120)
    reflected = sum(len(d) for d in res.truth.remote_nlos_m)
    share = reflected / sum(res.truth.visible_remote)
    assert 0.2 <= share <= 0.4, share
    delays = [d for epoch in res.truth.remote_nlos_m for d in epoch.values()]
    assert min(delays) >= 10.0 and max(delays) <= 60.0
    # a few dB down: the C/N0 of a reflection stays within what direct signals show
    for epoch, clean, nlos in zip(res.remote[:30], open_sky.remote[:30], res.truth.remote_nlos_m[:30],
                                  strict=True):
        cn0_direct = [o.cn0_dbhz for o in clean.observations]
        for o in epoch.observations:
            if o.prn in nlos:
                assert o.cn0_dbhz >= min(cn0_direct) - 6.0
    assert all(len(d) < v for d, v in zip(res.truth.remote_nlos_m, res.truth.visible_remote, strict=True))
    # NLOS state changes flag a loss of lock on the carrier
    slips = sum(o.cycle_slip for e in res.remote[1:] for o in e.observations)
    assert slips > 0


def test_nlos_config_refuses_a_reversed_range() -> None:
    with pytest.raises(ConfigError, match="nlos_delay_m"):
        load_simulation_config(overrides={"nlos_delay_m": [60.0, 10.0]})


def test_cn0_variance_model() -> None:
    el = np.radians([30.0, 30.0, 30.0, 30.0])
    cn0 = np.array([45.0, 35.0, 55.0, math.nan])
    var = solutions.pseudorange_noise_variances(el, cn0, 0.2, 0.2, 0.5, 45.0)
    base = 0.2**2 + (0.2 / 0.5) ** 2
    assert var == pytest.approx([base + 0.25, base + 2.5, base + 0.025, base + 0.25])
    assert solutions.pseudorange_noise_variances(el, cn0, 0.2, 0.2, 0.0, 45.0) == pytest.approx([base] * 4)


def _errors(res, store, iono, solver):  # type: ignore[no-untyped-def]
    errors, inside = [], []
    for epoch, truth in zip(res.remote, res.truth.remote_pos_e, strict=True):
        sol = single_point_position(epoch, store, solver, iono)
        err = helpers.enu(truth, sol.pos_e - truth)
        sd = np.sqrt(np.diag(cov_enu(sol.cov_e[:3, :3], sol.pos_e)))
        errors.append(err)
        inside.append(np.abs(err) <= 2.0 * sd)
    return np.array(errors), np.mean(inside, axis=0)


def test_m_estimator_beats_fde_alone_on_reflections(urban_run) -> None:  # type: ignore[no-untyped-def]
    res, store, iono = urban_run
    s = helpers.settings(systems="G")
    fde_err, _ = _errors(res, store, iono, dataclasses.replace(s.solver, robust="fde"))
    rob_err, rob_inside = _errors(res, store, iono, dataclasses.replace(s.solver, robust="m_estimator"))
    assert len(rob_err) == len(res.remote)                           # every epoch solved
    h95_fde = np.percentile(np.hypot(fde_err[:, 0], fde_err[:, 1]), 95)
    h95_rob = np.percentile(np.hypot(rob_err[:, 0], rob_err[:, 1]), 95)
    assert h95_fde > 10.0, h95_fde                                    # the reflections do hurt
    assert h95_rob < 3.0, h95_rob
    assert np.all(rob_inside >= 0.9), rob_inside


def test_m_estimator_changes_nothing_without_outliers() -> None:
    cfg = helpers.white_noise_simulation()
    res, store, iono = helpers.run_sim(cfg, 5)
    s = helpers.settings(systems="G")
    for epoch in res.remote:
        a = single_point_position(epoch, store, dataclasses.replace(s.solver, robust="fde"), iono)
        b = single_point_position(epoch, store, dataclasses.replace(s.solver, robust="m_estimator"), iono)
        assert not b.fde.excluded
        assert np.allclose(a.pos_e, b.pos_e, atol=1e-6)


def test_failed_test_inflates_the_covariance() -> None:
    """An epoch whose residuals stay inconsistent (every satellite noisier than the model) keeps
    its solution with the covariance scaled by the a-posteriori variance factor."""
    cfg = helpers.white_noise_simulation(code_sigma_floor_m=5.0, code_sigma_elevation_m=5.0)
    res, store, iono = helpers.run_sim(cfg, 3)
    s = helpers.settings(systems="G", max_exclusions=0)
    solver = dataclasses.replace(s.solver, robust="fde")
    sol = single_point_position(res.remote[0], store, solver, iono)
    assert sol.fde.tested and not sol.fde.passed
    assert sol.variance_factor == pytest.approx(sol.fde.statistic / sol.fde.dof)
    assert sol.variance_factor > 1.0


# --- DGPS: the same estimator and weighting on the double differences -------------------------

def _dgps_errors(res, store, iono, solver, dd):  # type: ignore[no-untyped-def]
    from insgps_ros.nav.gnss.pipeline import dgps_solutions

    truth = dict(zip(res.truth.gps_ns, res.truth.remote_pos_e, strict=True))
    sols = list(dgps_solutions(res.remote, res.master, helpers.MASTER_POS_E, store, solver, dd, iono))
    assert all(s.mode == "dgps" for s in sols)
    errors = np.array([helpers.enu(truth[s.gps_ns], s.pos_e - truth[s.gps_ns]) for s in sols])
    sds = np.array([np.sqrt(np.diag(cov_enu(s.pos_cov_e, s.pos_e))) for s in sols])
    return errors, np.mean(np.abs(errors) <= 2.0 * sds, axis=0), sols


def test_dgps_m_estimator_beats_fde_alone_on_reflections(urban_run) -> None:  # type: ignore[no-untyped-def]
    res, store, iono = urban_run
    s = helpers.settings(systems="G").for_receiver("ublox")
    fde_err, _, _ = _dgps_errors(res, store, iono, dataclasses.replace(s.solver, robust="fde"), s.dd)
    rob_err, rob_inside, sols = _dgps_errors(res, store, iono,
                                             dataclasses.replace(s.solver, robust="m_estimator"), s.dd)
    assert len(rob_err) == len(res.remote)                           # every epoch solved by DGPS
    h95_fde = np.percentile(np.hypot(fde_err[:, 0], fde_err[:, 1]), 95)
    h95_rob = np.percentile(np.hypot(rob_err[:, 0], rob_err[:, 1]), 95)
    assert h95_fde > 10.0, h95_fde                                    # the reflections do hurt
    assert h95_rob < 3.0, h95_rob
    assert np.all(rob_inside >= 0.9), rob_inside
    # what the estimator removed are mostly the reflected satellites
    removed = [(k, s.gps_ns) for s in sols for k, why in s.dgps.fde.excluded.items()
               if why.startswith("robust")]
    assert removed
    nlos = {t: set(d) for t, d in zip(res.truth.gps_ns, res.truth.remote_nlos_m, strict=True)}
    hits = sum(int(k[1:]) in nlos[t] for k, t in removed)
    assert hits / len(removed) >= 0.8, (hits, len(removed))


def test_dgps_m_estimator_changes_nothing_without_outliers() -> None:
    from insgps_ros.nav.gnss.double_difference import EpochPair, form_double_differences
    from insgps_ros.nav.gnss.solutions import dgps_position

    cfg = helpers.white_noise_simulation()
    res, store, _ = helpers.run_sim(cfg, 5)
    s = helpers.settings(systems="G")
    for rem, mas, truth in zip(res.remote, res.master, res.truth.remote_pos_e, strict=True):
        dde = form_double_differences(EpochPair(rem, mas), store, helpers.MASTER_POS_E, truth, s.dd)
        a = dgps_position(dde, truth, dataclasses.replace(s.solver, robust="fde"))
        b = dgps_position(dde, truth, dataclasses.replace(s.solver, robust="m_estimator"))
        assert not b.fde.excluded and b.variance_factor == 1.0
        assert np.allclose(a.pos_e, b.pos_e, atol=1e-6)


def test_dgps_failed_test_inflates_the_covariance() -> None:
    from insgps_ros.nav.gnss.double_difference import EpochPair, form_double_differences
    from insgps_ros.nav.gnss.solutions import dgps_position

    cfg = helpers.white_noise_simulation(code_sigma_floor_m=5.0, code_sigma_elevation_m=5.0)
    res, store, _ = helpers.run_sim(cfg, 3)
    s = helpers.settings(systems="G", max_exclusions=0)
    dde = form_double_differences(EpochPair(res.remote[0], res.master[0]), store, helpers.MASTER_POS_E,
                                  res.truth.remote_pos_e[0], s.dd)
    sol = dgps_position(dde, res.truth.remote_pos_e[0], dataclasses.replace(s.solver, robust="fde"))
    assert sol.fde.tested and not sol.fde.passed
    assert sol.variance_factor == pytest.approx(sol.fde.statistic / sol.fde.dof) and sol.variance_factor > 1.0
    plain = solutions._dgps_once(dde, res.truth.remote_pos_e[0], s.solver)
    assert sol.cov_e == pytest.approx(plain.cov_e * sol.variance_factor)


def test_dd_cn0_weighting_uses_each_receivers_profile() -> None:
    """With ``dd_cn0_weighting`` each receiver's single-difference variance gets the C/N0 term of
    its own receiver type (the SPP model); without it the elevation model alone (as shipped)."""
    from insgps_ros.nav.gnss import batch
    from insgps_ros.nav.gnss.double_difference import EpochPair, form_double_differences

    res, store, _ = helpers.run_sim(helpers.white_noise_simulation(), 1)
    rem, mas = res.remote[0], res.master[0]
    shipped = helpers.settings(systems="G")
    assert shipped.for_receiver("ublox", "septentrio").dd.cn0_sigma_remote_m == 0.0
    s = dataclasses.replace(shipped, dd_cn0_weighting=True).for_receiver("ublox", "septentrio")
    assert s.dd.cn0_sigma_remote_m == 0.5 and s.dd.cn0_sigma_master_m == 0.25
    same = dataclasses.replace(shipped, dd_cn0_weighting=True).for_receiver("ublox")
    assert same.dd.cn0_sigma_master_m == 0.5                        # master type unknown: the remote's
    for dd_cfg, weighted in ((shipped.for_receiver("ublox", "septentrio").dd, False), (s.dd, True)):
        dde = form_double_differences(EpochPair(rem, mas), store, helpers.MASTER_POS_E,
                                      res.truth.remote_pos_e[0], dd_cfg)
        keys = list(dde.remote.transmissions.keys)
        cn0_r = {f"G{o.prn:02d}": o.cn0_dbhz for o in rem.observations}
        cn0_m = {f"G{o.prn:02d}": o.cn0_dbhz for o in mas.observations}
        expected = (batch.pseudorange_noise_variances(
            dde.remote.elevation_rad, np.array([cn0_r[k] for k in keys]), dd_cfg.pseudorange_sigma_floor_m,
            dd_cfg.pseudorange_sigma_elevation_m, 0.5 if weighted else 0.0, 45.0)
            + batch.pseudorange_noise_variances(
            dde.master.elevation_rad, np.array([cn0_m[k] for k in keys]), dd_cfg.pseudorange_sigma_floor_m,
            dd_cfg.pseudorange_sigma_elevation_m, 0.25 if weighted else 0.0, 45.0))
        assert [dde.pseudorange.sd_variances[k] for k in keys] == pytest.approx(expected.tolist())


def test_spp_linearisation_cache_changes_no_bit(urban_run, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """SPP caches the model of every satellite per epoch and position (FDE trials and IRLS steps
    start from one solution): the same doubles as computing it each time on the subset, on
    reflected epochs where FDE and the robust estimator re-solve many times."""
    from collections import Counter

    from insgps_ros.nav.gnss import batch

    res, store, iono = urban_run
    s = helpers.settings(systems="G")
    solvers = [dataclasses.replace(s.solver, robust=r) for r in ("fde", "m_estimator")]
    epochs = res.remote[:40]
    cached = [single_point_position(e, store, c, iono) for c in solvers for e in epochs]
    hits: list[bool] = []   # asked for the position of the call before (what the cache serves)
    original = solutions._SppInput.linearisation

    def uncached(self, pos_e, config, iono_, gps_ns):  # type: ignore[no-untyped-def]
        hits.append(pos_e.tobytes() in self._geometry)
        self._geometry.clear()
        return original(self, pos_e, config, iono_, gps_ns)

    monkeypatch.setattr(solutions._SppInput, "linearisation", uncached)
    fresh = [single_point_position(e, store, c, iono) for c in solvers for e in epochs]
    assert sum(hits) > 100                        # the cache had been hit (re-solves at one position)
    assert any(sol.fde.excluded for sol in cached)
    for a, b in zip(cached, fresh, strict=True):
        assert a.pos_e.tolist() == b.pos_e.tolist() and a.cov_e.tolist() == b.cov_e.tolist()
        assert a.fde.excluded == b.fde.excluded and a.residuals_m == b.residuals_m
    # the subset of a linearisation is the subset computed alone
    data = solutions._spp_input(epochs[0], store, s.solver, Counter())
    lin = data.linearisation(cached[0].pos_e, s.solver, iono, epochs[0].gps_ns)
    rows = np.flatnonzero(lin.el >= s.solver.elevation_mask_rad)[1::2]
    alone = solutions._atmosphere_m(lin.site, lin.el[rows], lin.az[rows], epochs[0].gps_ns, s.solver, iono)
    assert [x.tolist() for x in lin.atmosphere(rows)] == [x.tolist() for x in alone]
    assert lin.pierce_distances(rows).tolist() == batch.pierce_point_distances_m(
        lin.site.lat_rad, lin.site.lon_rad, lin.el[rows], lin.az[rows]).tolist()
