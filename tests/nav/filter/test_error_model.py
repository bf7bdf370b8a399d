"""The e-frame error model (eqs. 5.8-5.13) against the nonlinear strapdown: the oracle for signs.

Perturb a true state by a known error (position, velocity, misalignment, gyro drift,
accelerometer bias), mechanize the true and the perturbed state over the same stretch of a van
drive (the perturbed one with the sensor errors added to its rates), and compare the difference
with Phi dx0. Also: the compiled propagation equals the numpy reference; Q is symmetric and grows.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from insgps_ros.nav import attitude as att
from insgps_ros.nav import strapdown as sd
from insgps_ros.nav import trajectory as tr
from insgps_ros.nav.filter import error_model, error_model_fast
from insgps_ros.nav.filter import states as ix
from insgps_ros.nav.filter.config import FilterConfig

DT_NS = 15_625_000


@pytest.fixture(scope="module")
def drive() -> tuple[tr.TruthSamples, np.ndarray, np.ndarray]:
    traj = tr.van_trajectory(10.0)
    n = 64 * 120
    t0 = 60.0  # the van starts moving at 60 s: accelerations and a turn follow
    cells = t0 + (np.arange(n * 10) + 0.5) / 640.0
    s = traj.sample(cells)
    omega = s.omega_ib_b.reshape(-1, 10, 3).mean(axis=1)
    f = s.f_b.reshape(-1, 10, 3).mean(axis=1)
    truth = traj.sample(t0 + np.arange(n + 1) / 64.0)
    return truth, omega, f


def _perturbed(state: sd.StrapdownState, dx: np.ndarray) -> sd.StrapdownState:
    q = att.quat_normalize(att.quat_mult(att.rotvec_to_quat(dx[ix.ATT]), state.q_e_b))
    return sd.StrapdownState(state.gps_ns, state.pos_e + dx[ix.POS], state.vel_e + dx[ix.VEL], q)


def _error(computed: sd.StateHistory, true: sd.StateHistory, i: int) -> np.ndarray:
    dq = att.quat_mult(computed.q_e_b[i], att.quat_conj(true.q_e_b[i]))
    return np.concatenate(
        [computed.pos_e[i] - true.pos_e[i], computed.vel_e[i] - true.vel_e[i], att.quat_to_rotvec(dq)]
    )


@pytest.mark.parametrize("seconds", [1.0, 20.0, 60.0])
def test_linear_model_matches_nonlinear_strapdown(
    drive: tuple[tr.TruthSamples, np.ndarray, np.ndarray], seconds: float
) -> None:
    truth, omega, f = drive
    # the perturbation below holds the gyro and accelerometer errors constant: so does the model
    # here (Gauss-Markov time constants far beyond the test; the fast path with the decay is
    # compared with the reference model below)
    cfg = dataclasses.replace(FilterConfig(), gyro_drift_time_constant_s=1e9, accel_bias_time_constant_s=1e9)
    n = int(seconds * 64)
    start = sd.StrapdownState(int(truth.gps_ns[0]), truth.pos_e[0], truth.vel_e[0], truth.q_e_b[0])
    _, true_hist = sd.integrate(start, omega[:n], f[:n], DT_NS)
    dx0 = np.zeros(ix.N_STATES)
    dx0[ix.POS] = [1.0, -2.0, 0.5]
    dx0[ix.VEL] = [0.05, 0.02, -0.03]
    dx0[ix.ATT] = np.radians([0.05, -0.08, 0.3])
    dx0[ix.GYRO] = np.radians([20.0, -15.0, 30.0]) / 3600.0
    dx0[ix.ACCEL] = np.array([2.0, -1.5, 1.0]) * 9.80665e-3
    _, pert_hist = sd.integrate(
        _perturbed(start, dx0), omega[:n] + dx0[ix.GYRO], f[:n] + dx0[ix.ACCEL], DT_NS
    )
    pos_start = np.vstack([start.pos_e[None], true_hist.pos_e[:-1]])
    q_start = np.vstack([start.q_e_b[None], true_hist.q_e_b[:-1]])
    phi, _ = error_model_fast.propagate(pos_start, q_start, omega[:n], f[:n], np.full(n, DT_NS / 1e9), cfg)
    predicted = phi @ dx0
    actual = _error(pert_hist, true_hist, n - 1)
    # The linear model omits products of errors (e.g. psi x (psi x f) t^2 / 2, psi x d t / 2): a few
    # per cent of each block's error for errors of this size.
    for block in (ix.POS, ix.VEL, ix.ATT):
        miss = np.linalg.norm(actual[block] - predicted[block])
        assert miss < 0.02 * np.linalg.norm(actual[block]) + 1e-9, (block, actual, predicted[:9])
    # and the error really is mostly explained (not two small numbers agreeing)
    assert np.linalg.norm(actual[:3]) > 1.0


def test_each_error_alone_has_the_right_sign(drive: tuple[tr.TruthSamples, np.ndarray, np.ndarray]) -> None:
    """One error state at a time over 30 s; the dominant resulting error matches in sign and size."""
    truth, omega, f = drive
    cfg = FilterConfig()
    n = 30 * 64
    start = sd.StrapdownState(int(truth.gps_ns[0]), truth.pos_e[0], truth.vel_e[0], truth.q_e_b[0])
    _, true_hist = sd.integrate(start, omega[:n], f[:n], DT_NS)
    pos_start = np.vstack([start.pos_e[None], true_hist.pos_e[:-1]])
    q_start = np.vstack([start.q_e_b[None], true_hist.q_e_b[:-1]])
    phi, _ = error_model_fast.propagate(pos_start, q_start, omega[:n], f[:n], np.full(n, DT_NS / 1e9), cfg)
    sizes = [(ix.ATT, np.radians(0.2)), (ix.GYRO, np.radians(50.0) / 3600.0), (ix.ACCEL, 5e-3 * 9.8)]
    for block, size in sizes:
        for axis in range(3):
            dx0 = np.zeros(ix.N_STATES)
            dx0[block.start + axis] = size
            _, pert = sd.integrate(
                _perturbed(start, dx0), omega[:n] + dx0[ix.GYRO], f[:n] + dx0[ix.ACCEL], DT_NS
            )
            actual = _error(pert, true_hist, n - 1)
            predicted = (phi @ dx0)[:9]
            big = np.abs(actual) > 0.2 * np.abs(actual[:6]).max()
            big[6:] = np.abs(actual[6:]) > 0.2 * np.abs(actual[6:]).max()
            np.testing.assert_array_equal(np.sign(actual[big]), np.sign(predicted[big]))
            np.testing.assert_allclose(predicted[big], actual[big], rtol=0.05)


def test_fast_propagation_equals_reference(drive: tuple[tr.TruthSamples, np.ndarray, np.ndarray]) -> None:
    truth, omega, f = drive
    cfg = FilterConfig()
    n = 200
    dt = np.full(n, DT_NS / 1e9)
    dt[0] = 0.004  # a partial step, as at a GPS epoch
    p1, q1 = error_model.propagate(truth.pos_e[:n], truth.q_e_b[:n], omega[:n], f[:n], dt, cfg)
    p2, q2 = error_model_fast.propagate(truth.pos_e[:n], truth.q_e_b[:n], omega[:n], f[:n], dt, cfg)
    np.testing.assert_allclose(p2, p1, rtol=1e-12, atol=1e-15)
    scale = np.sqrt(np.outer(np.diag(q1), np.diag(q1)))  # correlations agree to 1e-10
    np.testing.assert_allclose(q2 / scale, q1 / scale, atol=1e-10)
    np.testing.assert_allclose(q2 / scale, q2.T / scale, atol=1e-10)
    assert np.all(np.linalg.eigvalsh(q2[:15, :15]) > -1e-20)
    # velocity variance: accelerometer random walk on 3 axes plus the tilt random walk through
    # gravity on the 2 horizontal ones, 3 q_a t + 2 g^2 q_g t^3 / 3
    t = dt.sum()
    expected = (
        3 * cfg.accel_noise_mps2_per_rthz**2 * t + 2 * 9.81**2 * cfg.gyro_noise_radps_per_rthz**2 * t**3 / 3.0
    )
    assert q2[3, 3] + q2[4, 4] + q2[5, 5] == pytest.approx(expected, rel=0.15)  # the van accelerates


def test_gravity_gradient_is_the_derivative_of_normal_gravity() -> None:
    from insgps_ros.nav import earth

    pos = earth.geodetic_to_ecef(np.radians(51.08), np.radians(-114.13), 1100.0)
    g = error_model.gravity_gradient_e(pos)
    num = np.empty((3, 3))
    for j in range(3):
        d = np.zeros(3)
        d[j] = 50.0
        num[:, j] = (earth.normal_gravity_e(pos + d) - earth.normal_gravity_e(pos - d)) / 100.0
    # J2 and the normal-gravity model differ from a point mass by < 0.5 % of the gradient
    np.testing.assert_allclose(g, num, atol=0.01 * np.abs(num).max())


def test_a_turn_adds_the_variance_of_the_unestimated_scale_factor() -> None:
    """Gyro scale factor as noise proportional to the rotation rate (config.py): a 90 deg turn
    (= the correlation angle) adds (sigma_s * 90 deg)^2 to the heading variance, the same turn
    without the term adds only the white noise's, and the compiled path equals the reference."""
    from insgps_ros.nav import earth

    lat, lon = np.radians(51.08), np.radians(-114.13)
    pos = earth.geodetic_to_ecef(lat, lon, 1100.0)
    dcm_e_l = earth.dcm_e_l(lat, lon)
    n, dt = 640, 1.0 / 64.0  # 10 s turning at 9 deg/s about the body z axis (= up, level)
    rate = np.radians(90.0) / (n * dt)
    yaw = rate * dt * np.arange(n)
    q = np.array([att.dcm_to_quat(dcm_e_l @ att.dcm_l_b_from_euler(0.0, 0.0, y)) for y in yaw])
    omega = np.tile([0.0, 0.0, rate], (n, 1))
    f = np.tile([0.0, 0.0, 9.81], (n, 1))
    up = dcm_e_l[:, 2]
    base = dataclasses.replace(FilterConfig(), gyro_drift_sigma_radps=0.0, gyro_scale_factor_sigma=2e-3,
                               gyro_scale_factor_correlation_rad=np.radians(90.0))
    added = {}
    for sigma in (0.0, 2e-3):
        cfg = dataclasses.replace(base, gyro_scale_factor_sigma=sigma)
        _, q_fast = error_model_fast.propagate(np.tile(pos, (n, 1)), q, omega, f, np.full(n, dt), cfg)
        _, q_ref = error_model.propagate(np.tile(pos, (n, 1)), q, omega, f, np.full(n, dt), cfg)
        np.testing.assert_allclose(q_fast[ix.ATT, ix.ATT], q_ref[ix.ATT, ix.ATT], rtol=1e-10, atol=1e-20)
        added[sigma] = float(up @ q_fast[ix.ATT, ix.ATT] @ up)
    white = base.gyro_noise_radps_per_rthz**2 * n * dt
    assert added[0.0] == pytest.approx(white, rel=5e-3)
    assert added[2e-3] - added[0.0] == pytest.approx((2e-3 * np.radians(90.0)) ** 2, rel=5e-3)
    # standing still: nothing from the scale factor
    _, q_still = error_model_fast.propagate(np.tile(pos, (n, 1)), q[:1].repeat(n, 0), np.zeros((n, 3)), f,
                                            np.full(n, dt), base)
    assert float(up @ q_still[ix.ATT, ix.ATT] @ up) == pytest.approx(white, rel=5e-3)
