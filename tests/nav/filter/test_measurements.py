"""Measurement models (eqs. 5.16-5.19, 7.5) against finite differences of their own predictions.

For an error state dx (computed minus true), the true state is the nominal corrected by dx; a
noise-free observation is the prediction at the true state, so the innovation at the nominal must
be H dx to first order. This checks signs and the lever-arm terms (misalignment, gyro drift).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from insgps_ros.nav import earth
from insgps_ros.nav import scenarios as sc
from insgps_ros.nav.filter import measurements as meas
from insgps_ros.nav.filter import states as ix
from insgps_ros.nav.filter.config import FilterConfig
from insgps_ros.nav.gnss.double_difference import EpochPair, form_double_differences
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.propagation import KlobucharCoefficients
from insgps_ros.nav.gnss.simulate import simulate, static_trajectory
from insgps_ros.nav.strapdown import StrapdownState, apply_correction, state_from_geodetic
from insgps_ros.params.gnss import load_gnss_settings

from . import helpers

ARM = np.array([0.4, 1.3, 1.5])
OMEGA = np.radians([3.0, -2.0, 25.0])  # turning at 25 deg/s: the lever-arm velocity matters


def _state() -> StrapdownState:
    return state_from_geodetic(
        helpers.START_NS,
        math.radians(51.08),
        math.radians(-114.13),
        1100.0,
        np.array([12.0, 8.0, 0.3]),
        math.radians(2.0),
        math.radians(-3.0),
        math.radians(130.0),
    )


def _true(state: StrapdownState, dx: np.ndarray) -> StrapdownState:
    return apply_correction(state, -dx[ix.POS], -dx[ix.VEL], -dx[ix.ATT])


def _dx(scale: float = 1.0) -> np.ndarray:
    dx = np.zeros(ix.N_STATES)
    dx[ix.POS] = [0.3, -0.2, 0.4]
    dx[ix.VEL] = [0.02, 0.03, -0.01]
    dx[ix.ATT] = np.radians([0.05, -0.04, 0.3])
    dx[ix.GYRO] = np.radians([0.05, 0.02, -0.03])
    return dx * scale


def test_antenna_jacobians_match_finite_differences() -> None:
    s = _state()
    dx = _dx()
    nominal = meas.antenna(s, ARM, OMEGA)
    true = meas.antenna(_true(s, dx), ARM, OMEGA - dx[ix.GYRO])
    # first order: what is left is second order in the misalignment (psi^2 |arm| / 2 ~ 3e-5 m)
    np.testing.assert_allclose(nominal.pos_e - true.pos_e, nominal.d_pos @ dx, atol=5e-5)
    np.testing.assert_allclose(nominal.vel_e - true.vel_e, nominal.d_vel @ dx, atol=5e-5)
    small = meas.antenna(_true(s, dx * 0.1), ARM, OMEGA - 0.1 * dx[ix.GYRO])
    np.testing.assert_allclose(nominal.pos_e - small.pos_e, nominal.d_pos @ dx * 0.1, atol=5e-7)
    # and the lever arm itself: eq. 5.16 at the IMU attitude
    np.testing.assert_allclose(nominal.pos_e - s.pos_e, s.dcm_e_b @ ARM, atol=1e-12)


def test_heading_model_sign_and_jacobian() -> None:
    s = _state()
    h, dh = meas.heading_of(s)
    assert h == pytest.approx(math.radians(130.0), abs=1e-9)  # clockwise from North, eq. 3.3
    dx = np.zeros(ix.N_STATES)
    dx[ix.ATT] = np.radians([0.2, -0.3, 0.5])
    h_true, _ = meas.heading_of(_true(s, dx))
    assert (h - h_true) == pytest.approx(float(dh @ dx[ix.ATT]), rel=2e-3)  # second order left
    # a positive rotation about Up (counter-clockwise) lowers the heading
    lat, lon, _ = earth.ecef_to_geodetic(s.pos_e)
    up = earth.dcm_e_l(lat, lon)[:, 2]
    assert float(dh @ up) == pytest.approx(-1.0, abs=1e-3)
    m = meas.heading(s, h_true, math.radians(0.2), FilterConfig(), s.gps_ns)
    np.testing.assert_allclose(m.z, m.h @ dx, rtol=2e-3)


def test_heading_rate_is_the_turn_rate() -> None:
    s = _state()
    omega_up = np.array([0.0, 0.0, math.radians(10.0)])  # body z is near Up: turning left
    assert meas.heading_rate(s, omega_up) == pytest.approx(-math.radians(10.0), rel=0.01)


@pytest.fixture(scope="module")
def dd_epoch() -> tuple[object, StrapdownState]:
    s = _state()
    settings = load_gnss_settings()
    store = EphemerisStore(settings.ephemeris, sc.synthetic_constellation(helpers.START_NS))
    cfg = helpers.scenario()
    master = sc.master_position(cfg)
    ant = meas.antenna(s, ARM, OMEGA)
    sim = simulate(
        store,
        KlobucharCoefficients.from_sequence([0.0] * 8),
        helpers.sim_config(cfg),
        helpers.START_NS,
        1,
        static_trajectory(ant.pos_e),
        master,
    )
    dd = form_double_differences(
        EpochPair(sim.remote[0], sim.master[0]), store, master, ant.pos_e, settings.dd
    )
    assert len(dd.pseudorange) >= 4 and dd.range_rate is not None
    return dd, s


def test_dd_pseudorange_and_doppler_jacobians(dd_epoch: tuple[object, StrapdownState]) -> None:
    dd, s = dd_epoch
    cfg = FilterConfig(lever_arm_b_m=ARM)
    dx = _dx()
    nominal = meas.antenna(s, ARM, OMEGA)
    true = meas.antenna(_true(s, dx), ARM, OMEGA - dx[ix.GYRO])
    pr = meas.dd_pseudorange(dd, nominal, cfg, s.gps_ns)  # type: ignore[arg-type]
    pred_true, _ = dd.predict_pseudorange(true.pos_e)  # type: ignore[attr-defined]
    pred_nom, _ = dd.predict_pseudorange(nominal.pos_e)  # type: ignore[attr-defined]
    np.testing.assert_allclose(pred_true - pred_nom, pr.h @ dx, rtol=2e-3, atol=1e-4)
    rr = meas.dd_range_rate(dd, nominal, cfg, s.gps_ns)  # type: ignore[arg-type]
    assert rr is not None
    rate_true, _, _ = dd.predict_range_rate(true.pos_e, true.vel_e)  # type: ignore[attr-defined]
    rate_nom, _, _ = dd.predict_range_rate(nominal.pos_e, nominal.vel_e)  # type: ignore[attr-defined]
    np.testing.assert_allclose(rate_true - rate_nom, rr.h @ dx, rtol=2e-3, atol=1e-5)
    # the full DD covariance is used (the reference satellite's single difference is shared)
    assert np.count_nonzero(pr.r - np.diag(np.diag(pr.r))) > 0
    assert pr.faults is not None and np.all(pr.faults[:, 0] == -1.0)
