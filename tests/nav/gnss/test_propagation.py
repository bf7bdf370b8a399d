"""Propagation models against RTKLIB's unit tests (github.com/tomojitakasu/RTKLIB,
test/utest/t_atmos.c: ionmodel, tropmodel with humidity 0.5, tropmapf = Niell), and geometry."""

from __future__ import annotations

import datetime as dt
import math

import numpy as np
import pytest

from insgps_ros.nav import earth
from insgps_ros.nav.gnss.ephemeris import GPS_OMEGA_E_RADPS
from insgps_ros.nav.gnss.propagation import (
    KlobucharCoefficients,
    StandardAtmosphere,
    elevation_azimuth,
    elevation_sigma,
    klobuchar_delay_m,
    niell_mapping,
    path_from_light_time,
    path_from_pseudorange,
    sagnac_range,
    tropo_delay_m,
)
from insgps_ros.nav.gnss.types import SPEED_OF_LIGHT_MPS

from .test_ephemeris import GPS_LABS_G04

D = math.radians
ION = KlobucharCoefficients.from_sequence([0.2e-7, -0.8e-8, -0.5e-7, 0.1e-6, 0.2e6, 0.2e6, -0.1e6, -0.1e7])
POS1, POS2, POS3 = (D(35), D(140), 100.0), (D(-80), D(-170), 1000.0), (D(10), D(30), 0.0)
AZEL1, AZEL2, AZEL3, AZEL4 = (D(60), D(75)), (D(190), D(3)), (D(350), D(60)), (0.0, D(90))
RTKLIB_ATMOSPHERE = StandardAtmosphere(1013.25, 15.0, 0.5, 6.5e-3)


def gps_ns(*ymdh: int) -> int:
    t = dt.datetime(*ymdh) - dt.datetime(1980, 1, 6)  # type: ignore[misc]
    return int(t.total_seconds()) * 1_000_000_000


@pytest.mark.parametrize(("t", "pos", "azel", "expected"), [
    ((2007, 1, 16, 1), POS1, AZEL1, 6.73590532099438),
    ((2007, 1, 16, 1), POS2, AZEL1, 3.56895382197387),
    ((2007, 1, 16, 1), POS3, AZEL1, 3.80716435655161),
    ((2007, 1, 16, 13), POS1, AZEL1, 5.21796954585452),
    ((2007, 1, 16, 22), POS1, AZEL1, 5.90190539264777),
    ((2007, 1, 16, 1), POS1, AZEL2, 21.6345415123632),
    ((2007, 1, 16, 1), POS1, AZEL3, 7.33844278822561),
    ((2007, 1, 16, 1), POS1, AZEL4, 6.58339711400694),
])
def test_klobuchar_matches_rtklib(t, pos, azel, expected) -> None:  # type: ignore[no-untyped-def]
    delay = klobuchar_delay_m(ION, pos[0], pos[1], azel[1], azel[0], gps_ns(*t))
    assert delay == pytest.approx(expected, abs=1e-8)


@pytest.mark.parametrize(("pos", "azel", "expected"), [
    (POS1, AZEL1, 2.44799870144088),
    (POS1, AZEL2, 45.1808916506163),
    (POS2, AZEL1, 2.17295817298152),
    (POS1, (D(190), D(-10)), 0.0),
    ((D(-80), D(-170), 100000.0), AZEL1, 0.0),
    ((D(-80), D(-170), -200.0), AZEL1, 0.0),
])
def test_saastamoinen_matches_rtklib(pos, azel, expected) -> None:  # type: ignore[no-untyped-def]
    delay = tropo_delay_m(pos[0], pos[2], azel[1], 1.0, RTKLIB_ATMOSPHERE, "cosecant")
    assert delay == pytest.approx(expected, abs=1e-8)


DOY_2007_01_16_06 = 16.25
DOY_2030_12_31_235959 = 365.0 + (86399.0 / 86400.0)


@pytest.mark.parametrize(("doy", "pos", "azel", "hydro", "wet"), [
    (DOY_2007_01_16_06, POS1, AZEL1, 1.035184526466435, 1.035233787448654),
    (DOY_2007_01_16_06, POS1, AZEL2, 14.643271711748200, 16.455045694559484),
    (DOY_2007_01_16_06, POS1, AZEL3, 1.154226397147367, 1.154481126139610),
    (DOY_2007_01_16_06, POS1, AZEL4, 1.0, 1.0),
    (DOY_2030_12_31_235959, POS1, AZEL1, 1.035184415128022, 1.035233787448654),
    (DOY_2007_01_16_06, POS2, AZEL1, 1.035186155749051, 1.035230548304367),
    (DOY_2007_01_16_06, POS3, AZEL1, 1.035181919429758, 1.035233200318210),
])
def test_niell_matches_rtklib(doy, pos, azel, hydro, wet) -> None:  # type: ignore[no-untyped-def]
    m_h, m_w = niell_mapping(pos[0], pos[2], azel[1], doy)
    assert m_h == pytest.approx(hydro, abs=1e-8)
    assert m_w == pytest.approx(wet, abs=1e-8)


def test_sagnac_range_against_first_order_formula() -> None:
    sat = np.array([15.6e6, 8.0e6, 19.9e6])
    rx = earth.geodetic_to_ecef(D(35), D(137), 100.0)
    rng, transit = sagnac_range(sat, rx)
    first_order = float(np.linalg.norm(sat - rx)) + GPS_OMEGA_E_RADPS / SPEED_OF_LIGHT_MPS * (
        sat[0] * rx[1] - sat[1] * rx[0])
    assert rng == pytest.approx(first_order, abs=2e-3)
    assert abs(rng - float(np.linalg.norm(sat - rx))) > 1.0      # the correction matters
    assert transit == pytest.approx(rng / SPEED_OF_LIGHT_MPS, rel=1e-15)


def test_transmission_time_from_pseudorange_equals_light_time() -> None:
    rx = earth.geodetic_to_ecef(D(35), D(137), 100.0)
    t_rx = GPS_LABS_G04.toe_gps_ns + 600 * 1_000_000_000
    path = path_from_light_time(GPS_LABS_G04, t_rx, rx)
    assert abs(path.rx_gps_ns - t_rx) <= 1
    rx_clock_bias_s = 3.2e-4
    pseudorange = path.range_m + SPEED_OF_LIGHT_MPS * (rx_clock_bias_s - path.sat.clock_bias_s)
    tag = t_rx + round(rx_clock_bias_s * 1e9)
    again = path_from_pseudorange(GPS_LABS_G04, tag, pseudorange, rx)
    assert abs(again.tx_gps_ns - path.tx_gps_ns) <= 1
    assert again.range_m == pytest.approx(path.range_m, abs=1e-5)


def test_elevation_azimuth() -> None:
    rx = earth.geodetic_to_ecef(D(35), D(137), 100.0)
    r = earth.dcm_e_l(D(35), D(137))
    up = rx + r @ np.array([0.0, 0.0, 2.0e7])
    north = rx + r @ np.array([0.0, 1.0e7, 1.0e7])
    east_low = rx + r @ np.array([1.0e7, 0.0, -1.0e6])
    assert elevation_azimuth(rx, up)[0] == pytest.approx(math.pi / 2)
    el, az = elevation_azimuth(rx, north)
    assert el == pytest.approx(D(45)) and min(az, 2 * math.pi - az) == pytest.approx(0.0, abs=1e-12)
    el, az = elevation_azimuth(rx, east_low)
    assert el < 0 and az == pytest.approx(D(90))


def test_elevation_sigma() -> None:
    assert elevation_sigma(math.pi / 2, 0.3, 0.4) == pytest.approx(0.5)
    assert elevation_sigma(D(30), 0.0, 0.2) == pytest.approx(0.4)
