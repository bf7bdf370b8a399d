"""Observation models (eqs. 4.1, 4.2, 4.4, 4.5) against the exact light-time geometry and
numerical differentiation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from insgps_ros.nav import earth
from insgps_ros.nav.gnss import observables
from insgps_ros.nav.gnss.propagation import path_from_light_time
from insgps_ros.nav.gnss.types import GPS_L1_HZ

from .test_ephemeris import GPS_LABS_G04

RX = earth.geodetic_to_ecef(math.radians(35.0), math.radians(137.0), 100.0)
T_RX = GPS_LABS_G04.toe_gps_ns + 900 * 1_000_000_000
VEL = np.array([12.0, -25.0, 3.0])


def _numeric_gradient(f, x: np.ndarray, h: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    grad = np.zeros(3)
    for i in range(3):
        dx = np.zeros(3)
        dx[i] = h
        grad[i] = (f(x + dx) - f(x - dx)) / (2 * h)
    return grad


def test_range_gradient_is_numerical_derivative() -> None:
    path = path_from_light_time(GPS_LABS_G04, T_RX, RX)
    _, grad = observables.geometric_range(path, RX)
    numeric = _numeric_gradient(lambda x: observables.geometric_range(path, x)[0], RX, 1.0)
    np.testing.assert_allclose(grad, numeric, atol=1e-9)


def test_range_rate_is_the_rate_of_the_exact_range() -> None:
    """rho(t) = exact light-time range to a moving receiver; eq. 4.5 with the light-time factor
    gives its derivative to 1e-5 m/s, closer than the plain first-order form."""
    def exact_range(t_ns: int) -> float:
        pos = RX + VEL * (t_ns - T_RX) / 1e9
        return path_from_light_time(GPS_LABS_G04, t_ns, pos).range_m

    h = 50_000_000
    numeric = (exact_range(T_RX + h) - exact_range(T_RX - h)) / (2 * h / 1e9)
    path = path_from_light_time(GPS_LABS_G04, T_RX, RX)
    rate, _, _ = observables.range_rate(path, RX, VEL)
    assert rate == pytest.approx(numeric, abs=1e-5)
    first_order = float((path.sat_pos_e - RX) @ (path.sat_vel_e - VEL)) / path.range_m
    assert abs(rate - numeric) < abs(first_order - numeric)


def test_range_rate_jacobians_are_numerical_derivatives() -> None:
    path = path_from_light_time(GPS_LABS_G04, T_RX, RX)
    _, d_pos, d_vel = observables.range_rate(path, RX, VEL)
    num_pos = _numeric_gradient(lambda x: observables.range_rate(path, x, VEL)[0], RX, 10.0)
    num_vel = _numeric_gradient(lambda v: observables.range_rate(path, RX, v)[0], VEL, 1.0)
    np.testing.assert_allclose(d_pos, num_pos, rtol=1e-4, atol=1e-10)
    np.testing.assert_allclose(d_vel, num_vel, atol=1e-10)


def test_pseudorange_and_doppler_predictions() -> None:
    path = path_from_light_time(GPS_LABS_G04, T_RX, RX)
    pred, grad = observables.predicted_pseudorange_m(path, RX, 1000.0, 3.0, 2.5)
    c = 299_792_458.0
    assert pred == pytest.approx(path.range_m + 1000.0 - c * path.sat.clock_bias_s + 5.5, abs=1e-6)
    assert grad @ (path.sat_pos_e - RX) < 0          # moving toward the satellite shortens the range
    rate, _, _d_vel = observables.predicted_range_rate_mps(path, RX, VEL, 7.0)
    plain, _, _ = observables.range_rate(path, RX, VEL)
    assert rate == pytest.approx(plain + 7.0 - c * path.sat.clock_drift_sps, abs=1e-9)


def test_doppler_sign() -> None:
    """RINEX Doppler is positive for an approaching satellite (negative range rate)."""
    assert observables.range_rate_to_doppler_hz(-100.0, GPS_L1_HZ) > 0
    assert observables.doppler_to_range_rate_mps(
        observables.range_rate_to_doppler_hz(-123.4, GPS_L1_HZ), GPS_L1_HZ) == pytest.approx(-123.4)
