"""E-frame mechanization against the trajectory generator's truth (not against itself).

The inputs here are exact interval means of the true rates (the average of the 640 Hz truth at
cell centres, what a perfect compensation delivers); the full chain from raw samples is tested in
test_compensation.py. Bounds measured when written: 10 min van, 64 Hz: position 7.8e-5 m,
velocity 1.8e-7 m/s, attitude 6.4e-7 deg; the asserts allow a few times that.
"""

from __future__ import annotations

import numpy as np
import pytest

from insgps_ros.nav import attitude as att
from insgps_ros.nav import earth, strapdown_fast
from insgps_ros.nav import strapdown as sd
from insgps_ros.nav import trajectory as tr
from insgps_ros.nav.errors import NavError

DT_NS = 15_625_000  # 64 Hz
VanRun = tuple[tr.TruthSamples, np.ndarray, np.ndarray]


@pytest.fixture(scope="module")
def van_run() -> VanRun:
    traj = tr.van_trajectory(10.0)
    cells = (np.arange(384_000) + 0.5) / 640.0
    s = traj.sample(cells)
    omega = s.omega_ib_b.reshape(-1, 10, 3).mean(axis=1)
    f = s.f_b.reshape(-1, 10, 3).mean(axis=1)
    truth = traj.sample(np.arange(len(omega) + 1) / 64.0)
    return truth, omega, f


def _errors(hist: sd.StateHistory, truth: tr.TruthSamples, first: int = 1) -> tuple[float, float, float]:
    sl = slice(first, first + len(hist))
    dp = np.linalg.norm(hist.pos_e - truth.pos_e[sl], axis=1).max()
    dv = np.linalg.norm(hist.vel_e - truth.vel_e[sl], axis=1).max()
    da = att.rotation_angle_between(att.quat_to_dcm(hist.q_e_b), att.quat_to_dcm(truth.q_e_b[sl])).max()
    return float(dp), float(dv), float(np.degrees(da))


def test_ten_minute_van_with_exact_increments(van_run: VanRun) -> None:
    truth, omega, f = van_run
    start = sd.StrapdownState(truth.gps_ns[0], truth.pos_e[0], truth.vel_e[0], truth.q_e_b[0])
    final, hist = sd.integrate(start, omega, f, DT_NS)
    dp, dv, da = _errors(hist, truth)
    assert dp < 5e-4 and dv < 1e-6 and da < 5e-6, (dp, dv, da)
    assert final.gps_ns == truth.gps_ns[-1]
    np.testing.assert_array_equal(hist.gps_ns, truth.gps_ns[1:])


def test_fast_path_matches_reference(van_run: VanRun) -> None:
    """50 s with the end of the first stop, the acceleration and the first turn: compiled == step()."""
    # numba is a declared dependency: its absence is a broken install, not a reason to skip
    assert strapdown_fast.AVAILABLE, "numba not importable: integrate() would run the slow reference path"
    truth, omega, f = van_run
    k0, n = 3500, 3200
    start = sd.StrapdownState(truth.gps_ns[k0], truth.pos_e[k0], truth.vel_e[k0], truth.q_e_b[k0],
                              omega[k0 - 1], f[k0 - 1])
    for config in (sd.StrapdownConfig(True), sd.StrapdownConfig(False)):
        ref_final, ref = sd.integrate_reference(start, omega[k0:k0 + n], f[k0:k0 + n], DT_NS, config)
        fast_final, fast = sd.integrate(start, omega[k0:k0 + n], f[k0:k0 + n], DT_NS, config)
        np.testing.assert_allclose(fast.pos_e, ref.pos_e, rtol=0, atol=1e-9)
        np.testing.assert_allclose(fast.vel_e, ref.vel_e, rtol=0, atol=1e-11)
        np.testing.assert_allclose(fast.q_e_b, ref.q_e_b, rtol=0, atol=1e-14)
        assert fast_final.gps_ns == ref_final.gps_ns
        np.testing.assert_array_equal(fast_final.prev_f_b, ref_final.prev_f_b)


def test_coning_sculling_negligible_for_the_van(van_run: VanRun) -> None:
    truth, omega, f = van_run
    start = sd.StrapdownState(truth.gps_ns[0], truth.pos_e[0], truth.vel_e[0], truth.q_e_b[0])
    _, on = sd.integrate(start, omega, f, DT_NS, sd.StrapdownConfig(True))
    _, off = sd.integrate(start, omega, f, DT_NS, sd.StrapdownConfig(False))
    assert np.abs(on.pos_e - off.pos_e).max() < 1e-3  # both are at the 1e-4 m level of truth


def test_coning_correction_works_under_coning_motion() -> None:
    """Classic coning (1 deg half-angle, 2 Hz): the two-interval term cuts the drift 100-fold."""
    alpha, rate = np.radians(1.0), 2 * np.pi * 2.0

    def q_cone(t: np.ndarray) -> np.ndarray:
        return np.stack([np.full_like(t, np.cos(alpha / 2)), np.sin(alpha / 2) * np.cos(rate * t),
                         np.sin(alpha / 2) * np.sin(rate * t), np.zeros_like(t)], axis=-1)

    def omega_b(t: np.ndarray) -> np.ndarray:  # 2 q* ⊗ dq/dt
        dq = np.stack([np.zeros_like(t), -np.sin(alpha / 2) * rate * np.sin(rate * t),
                       np.sin(alpha / 2) * rate * np.cos(rate * t), np.zeros_like(t)], axis=-1)
        return 2.0 * att.quat_mult(att.quat_conj(q_cone(t)), dq)[..., 1:]

    def truth_q(t: np.ndarray) -> np.ndarray:  # e and i coincide at t = 0
        earth_rot = att.rotvec_to_quat(np.stack([0 * t, 0 * t, -earth.OMEGA_IE_RADPS * t], axis=-1))
        return att.quat_mult(earth_rot, q_cone(t))

    n, dt = 640, 1 / 64
    x, w = np.polynomial.legendre.leggauss(8)
    nodes = np.arange(n)[:, None] * dt + (x[None, :] + 1) / 2 * dt
    omega = (omega_b(nodes) * w[None, :, None]).sum(axis=1) / 2
    start = sd.StrapdownState(0, earth.geodetic_to_ecef(0.9, -2.0, 1000.0), np.zeros(3),
                              truth_q(np.array(0.0)))
    ends = np.arange(1, n + 1) * dt
    errs = []
    for config in (sd.StrapdownConfig(True), sd.StrapdownConfig(False)):
        _, hist = sd.integrate(start, omega, np.zeros((n, 3)), DT_NS, config)
        errs.append(float(att.rotation_angle_between(att.quat_to_dcm(hist.q_e_b[-1]),
                                                     att.quat_to_dcm(truth_q(ends[-1])))))
    assert errs[0] < errs[1] / 50.0, errs
    assert np.degrees(errs[0]) < 2e-4


def test_static_stays_put_for_ten_minutes() -> None:
    traj = tr.static_trajectory(600.0)
    s = traj.sample(np.array([0.0]))
    n = 600 * 64
    omega = np.repeat(s.omega_ib_b, n, axis=0)
    f = np.repeat(s.f_b, n, axis=0)
    start = sd.StrapdownState(0, s.pos_e[0], s.vel_e[0], s.q_e_b[0])
    final, _ = sd.integrate(start, omega, f, DT_NS)
    assert np.linalg.norm(final.pos_e - s.pos_e[0]) < 1e-6
    assert np.linalg.norm(final.vel_e) < 1e-8
    assert float(att.rotation_angle_between(final.dcm_e_b, start.dcm_e_b)) < 1e-10  # round-off only


def test_partial_and_uneven_steps() -> None:
    """Splitting a constant-rate interval into two steps gives the same state (to 2nd order)."""
    traj = tr.static_trajectory(1.0)
    s = traj.sample(np.array([0.0]))
    start = sd.StrapdownState(0, s.pos_e[0], np.array([10.0, -3.0, 1.0]), s.q_e_b[0])
    omega, f = np.array([0.01, -0.2, 0.3]), np.array([0.5, 1.0, 9.0])
    one = sd.step(start, omega, f, DT_NS)
    two = sd.step(sd.step(start, omega, f, 5_000_000), omega, f, DT_NS - 5_000_000)
    assert two.gps_ns == one.gps_ns == DT_NS
    np.testing.assert_allclose(two.pos_e, one.pos_e, atol=2e-6)
    np.testing.assert_allclose(two.vel_e, one.vel_e, atol=2e-6)
    with pytest.raises(NavError, match="dt_ns 0 must be > 0"):
        sd.step(start, omega, f, 0)


def test_state_is_an_immutable_snapshot_and_validated() -> None:
    st = sd.state_from_geodetic(5, 0.9, -2.0, 1000.0, np.array([1.0, 2.0, 3.0]), 0.1, -0.2, 4.0)
    with pytest.raises(ValueError, match="read-only"):
        st.pos_e[0] = 0.0
    g = sd.state_geodetic(st)
    np.testing.assert_allclose([g.lat_rad, g.lon_rad, g.height_m], [0.9, -2.0, 1000.0], atol=1e-9)
    np.testing.assert_allclose(g.vel_l, [1.0, 2.0, 3.0], atol=1e-12)
    np.testing.assert_allclose([g.roll_rad, g.pitch_rad, g.heading_rad], [0.1, -0.2, 4.0], atol=1e-12)
    with pytest.raises(NavError, match=r"q_e_b .* is not a unit quaternion"):
        sd.StrapdownState(0, st.pos_e, st.vel_e, np.array([1.0, 1.0, 0.0, 0.0]))
    with pytest.raises(NavError, match="vel_e must be 3 finite numbers"):
        sd.StrapdownState(0, st.pos_e, np.array([np.nan, 0.0, 0.0]), st.q_e_b)


def test_apply_correction() -> None:
    st = sd.state_from_geodetic(0, 0.9, -2.0, 1000.0, np.zeros(3), 0.0, 0.0, 0.0)
    eps = np.array([1e-3, -2e-3, 5e-4])
    true_dcm = st.dcm_e_b
    computed = sd.StrapdownState(0, st.pos_e + 1.0, st.vel_e - 0.5,
                                 att.dcm_to_quat(att.quat_to_dcm(att.rotvec_to_quat(-eps)) @ true_dcm))
    fixed = sd.apply_correction(computed, -np.ones(3), 0.5 * np.ones(3), eps)
    np.testing.assert_allclose(fixed.pos_e, st.pos_e, atol=1e-9)
    np.testing.assert_allclose(fixed.vel_e, st.vel_e, atol=1e-12)
    assert float(att.rotation_angle_between(fixed.dcm_e_b, true_dcm)) < 1e-12


def test_ideal_sensors_ten_minute_van_through_the_full_chain() -> None:
    """Issue 3 acceptance: ideal MotionPak (volts, no errors, no quantization), raw 640 Hz ->
    Butterworth + 10:1 average -> channel calibration -> mechanization, exact initial state.

    Measured when written: position 7.9e-5 m, velocity 2.1e-7 m/s, attitude 1.0e-6 deg (max over
    the 10 min). Bounds held here: 1 mm, 1e-5 m/s, 1e-4 deg (well inside "cm and millidegrees").
    """
    from insgps_ros.nav.imu import compensation as cp
    from insgps_ros.nav.imu import motionpak as mp

    traj = tr.van_trajectory(10.0, start_gps_ns=1_400_000_000 * 10**9)
    channels = cp.ChannelCalibration(np.array([2.8648] * 3 + [0.12746] * 3 + [0.01]),
                                     np.array([0.0] * 6 + [2.7315]))
    sim = mp.MotionPakSimulator(mp.MotionPakModel.ideal(), channels, daq=None,
                                power_on_gps_ns=traj.start_gps_ns)
    chain = cp.ImuCompensator(cp.LowpassDesign(), cp.SensorCompensation(), channels)
    t0 = traj.sample(np.array([0.0]))
    mech = sd.Mechanizer(sd.StrapdownState(t0.gps_ns[0], t0.pos_e[0], t0.vel_e[0], t0.q_e_b[0]))
    parts = []
    for ns, volts in mp.simulate(traj, sim, block_samples=50_000):
        out = chain.process(int(ns[0]), volts)
        parts.append(mech.process(out.gps_ns_end, out.omega_ib_b, out.f_b, out.dt_ns))
    full = sd.concat_histories(parts)
    inside = full.gps_ns <= traj.start_gps_ns + 600 * 10**9
    truth = traj.sample_gps(full.gps_ns[inside])
    hist = sd.StateHistory(full.gps_ns[inside], full.pos_e[inside], full.vel_e[inside], full.q_e_b[inside])
    assert len(hist) > 38_000
    dp, dv, da = _errors(hist, truth, first=0)
    assert dp < 1e-3 and dv < 1e-5 and da < 1e-4, (dp, dv, da)
