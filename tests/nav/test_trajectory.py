"""The trajectory generator against finite differences of its own truth, in the e frame.

The generator computes omega_ib_b and f_b from l-frame formulas (Euler rates, transport rate,
Coriolis). Here they are checked against the e-frame definitions, evaluated by central differences
of the generated position and attitude and with the existing ECEF gravity function:
    v_e = d pos_e/dt,  C_b^e f_b = d v_e/dt + 2 omega_ie × v_e - g_e(pos_e),
    omega_ib_b = rotation rate of q_e_b + C_e^b omega_ie^e.
"""

from __future__ import annotations

import numpy as np
import pytest

from insgps_ros.nav import attitude as att
from insgps_ros.nav import earth
from insgps_ros.nav import trajectory as tr
from insgps_ros.nav.errors import NavError

H_S = 1e-3  # finite-difference step


@pytest.fixture(scope="module")
def van() -> tr.Trajectory:
    return tr.van_trajectory(10.0)


def _check_against_finite_differences(traj: tr.Trajectory, times: np.ndarray) -> None:
    mid = traj.sample(times)
    lo = traj.sample(times - H_S)
    hi = traj.sample(times + H_S)
    # Velocity: O(h^2) central difference, jerk < 5 m/s^3 here: error < 1e-6 m/s.
    np.testing.assert_allclose((hi.pos_e - lo.pos_e) / (2 * H_S), mid.vel_e, atol=2e-6)
    dcm_e_l = earth.dcm_e_l_array(mid.lat_rad, mid.lon_rad)
    np.testing.assert_allclose(mid.vel_e, np.einsum("nij,nj->ni", dcm_e_l, mid.vel_l), atol=1e-12)
    acc_e = (hi.vel_e - lo.vel_e) / (2 * H_S)
    g_e = np.array([earth.normal_gravity_e(p) for p in mid.pos_e])
    f_e = acc_e + 2.0 * np.cross(earth.OMEGA_IE_E, mid.vel_e) - g_e
    dcm_e_b = att.quat_to_dcm(mid.q_e_b)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", dcm_e_b, mid.f_b), f_e, atol=2e-6)
    # Angular rate: rotation between the attitudes at t-h and t+h.
    rel = att.quat_mult(att.quat_conj(lo.q_e_b), hi.q_e_b)
    omega_eb_b = att.quat_to_rotvec(rel) / (2 * H_S)
    omega_ie_b = np.einsum("nji,j->ni", dcm_e_b, earth.OMEGA_IE_E)
    np.testing.assert_allclose(omega_eb_b + omega_ie_b, mid.omega_ib_b, atol=2e-7)


def test_van_signals_match_e_frame_definitions(van: tr.Trajectory) -> None:
    rng = np.random.default_rng(3)
    times = np.sort(rng.uniform(0.01, van.duration_s - 0.01, 400))
    _check_against_finite_differences(van, times)


def test_aircraft_signals_match_e_frame_definitions() -> None:
    plane = tr.aircraft_trajectory()
    times = np.linspace(0.5, plane.duration_s - 0.5, 300)
    _check_against_finite_differences(plane, times)


def test_aircraft_turns_are_banked_and_coordinated() -> None:
    plane = tr.aircraft_trajectory()
    # Steady part of the 180 deg turn (150..180 s, ramps of 6 s): bank atan(v r / g0).
    s = plane.sample(np.array([165.0]))
    rate = np.radians(180.0) / (30.0 - 6.0)
    assert float(s.roll_rad[0]) == pytest.approx(np.arctan(60.0 * rate / tr.G0_MPS2), rel=1e-9)
    # Coordinated: almost no lateral specific force (g0 vs local gravity, transport rate: < 0.02).
    assert abs(float(s.f_b[0, 0])) < 0.02
    assert float(s.f_b[0, 2]) > 9.81 / np.cos(float(s.roll_rad[0])) - 0.05


def test_manoeuvres_do_what_they_say(van: tr.Trajectory) -> None:
    s = van.sample(np.array([0.0, 30.0, 75.0, 105.0, 130.0, 600.0]))
    np.testing.assert_array_equal(s.vel_l[:2], 0.0)
    # After accelerate(10 s -> 12 m/s) and the first 90 deg right turn.
    assert np.linalg.norm(s.vel_l[2]) == pytest.approx(12.0)
    assert np.degrees(s.heading_rad[3]) == pytest.approx(45.0 + 90.0, abs=1e-9)
    # On the 3 deg climb, pitch equals the path angle and the velocity points along the body y axis.
    np.testing.assert_allclose(np.degrees(s.pitch_rad[4]), 3.0, atol=1e-9)
    dcm_l_b = att.dcm_l_b_from_euler(s.roll_rad[4], s.pitch_rad[4], att.yaw_from_heading(s.heading_rad[4]))
    np.testing.assert_allclose(dcm_l_b @ np.array([0.0, 12.0, 0.0]), s.vel_l[4], atol=1e-9)
    assert np.all(s.vel_l[5] == 0.0)
    # Static: the gyros see the Earth rate, the accelerometers gravity.
    assert np.linalg.norm(s.omega_ib_b[0]) == pytest.approx(earth.OMEGA_IE_RADPS, rel=1e-12)
    lat, _, h = earth.ecef_to_geodetic(s.pos_e[0])
    g = np.linalg.norm(earth.normal_gravity_l(lat, h))
    assert np.linalg.norm(s.f_b[0]) == pytest.approx(g, rel=1e-12)


def test_sample_grid_is_exact_ns() -> None:
    traj = tr.static_trajectory(2.0, start_gps_ns=10**18)
    ns = traj.sample_times_ns(640.0)
    assert len(ns) == 1281 and ns[0] == 10**18 and np.all(np.diff(ns) == 1_562_500)
    with pytest.raises(NavError, match="whole-ns"):
        traj.sample_times_ns(700.0)


@pytest.mark.parametrize(("segments", "message"), [
    ([], "no segments"),
    ([tr.stop(0.0)], "duration 0.0 must be > 0"),
    ([tr.accelerate(5.0, 10.0), tr.stop(5.0)], "decelerate to 0 first"),
    ([tr.turn(10.0, 90.0, 6.0)], "ramp_s 6.0 must be in"),
    ([tr.climb(10.0, 70.0)], "path angle 70.0 deg not allowed"),
    ([tr.Segment("hover", 3.0)], "kind 'hover' not allowed"),  # type: ignore[arg-type]
])
def test_bad_segments_are_refused(segments: list[tr.Segment], message: str) -> None:
    with pytest.raises(NavError, match=message):
        tr.Trajectory(segments, 51.0, -114.0, 1000.0)


def test_sampling_outside_refused(van: tr.Trajectory) -> None:
    with pytest.raises(NavError, match="outside"):
        van.sample(np.array([700.0]))
