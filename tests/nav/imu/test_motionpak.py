"""MotionPak sensor model against the thesis' own numbers (§2.3, Tables 2.2, 2.3)."""

from __future__ import annotations

import numpy as np
import pytest

from insgps_ros.nav import trajectory as tr
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.imu import compensation as cp
from insgps_ros.nav.imu import motionpak as mp
from insgps_ros.params import imu_sampler, imu_sim

T_NS = 1_562_500
D2R = np.pi / 180


@pytest.fixture(scope="module")
def static_default() -> tuple[np.ndarray, np.ndarray, mp.MotionPakSimulator]:
    """10 s static with the shipped model and channels, in engineering units and volts."""
    model = imu_sim.load_motionpak_model()
    channels, daq = imu_sampler.load_channels()
    traj = tr.static_trajectory(10.0)
    ns = traj.sample_times_ns(640.0)[:6400]
    truth = traj.sample_gps(ns)
    sim = mp.MotionPakSimulator(model, channels, daq, power_on_gps_ns=0)
    volts = sim.sample_volts(ns, truth.omega_ib_b, truth.f_b)
    return ns, volts, sim


def test_static_scatter_matches_section_2_3(static_default: tuple[np.ndarray, np.ndarray,
                                                                  mp.MotionPakSimulator]) -> None:
    """§2.3: static std 0.19-0.34 deg/s (gyros, incl. the fork lines) and 1-2 mg (accelerometers)."""
    _, volts, sim = static_default
    units = sim.channels.to_units(volts)
    gyro_std = units[:, :3].std(axis=0) / D2R
    accel_std = units[:, 3:6].std(axis=0) / 9.80665e-3
    assert np.all((gyro_std > 0.19) & (gyro_std < 0.36)), gyro_std
    assert np.all((accel_std > 1.0) & (accel_std < 2.0)), accel_std


def test_fork_lines_have_the_section_2_3_amplitudes(static_default: tuple[np.ndarray, np.ndarray,
                                                                          mp.MotionPakSimulator]) -> None:
    ns, volts, sim = static_default
    units = sim.channels.to_units(volts)
    t = ns / 1e9
    for axis, amp in enumerate([0.4, 0.2, 0.3]):
        w = 2 * np.pi * sim.model.fork_frequency_hz[axis] * t
        basis = np.column_stack([np.sin(w), np.cos(w), np.ones_like(t)])
        coef, *_ = np.linalg.lstsq(basis, units[:, axis], rcond=None)
        assert np.hypot(coef[0], coef[1]) / D2R == pytest.approx(amp, abs=0.015)


def test_white_noise_density_convention() -> None:
    """sigma per sample = N sqrt(fs): one-second means scatter by N (deg/s per sqrt(Hz) x 1/sqrt(s))."""
    n_density = 0.0075 * D2R
    model = mp.MotionPakModel(gyro_noise_radps_per_rthz=np.full(3, n_density), seed=5)
    sim = mp.MotionPakSimulator(model, cp.ChannelCalibration(np.ones(7), np.zeros(7)))
    n = 640 * 400
    out = sim.sample_units(np.arange(n, dtype=np.int64) * T_NS, np.zeros((n, 3)), np.zeros((n, 3)))
    means = out[:, :3].reshape(400, 640, 3).mean(axis=1)
    assert means.std(axis=0) / n_density == pytest.approx(np.ones(3), rel=0.12)
    assert out[:, :3].std(axis=0) / (n_density * np.sqrt(640)) == pytest.approx(np.ones(3), rel=0.01)


def test_warm_up_temperature_and_channel() -> None:
    model = imu_sim.load_motionpak_model()
    channels, _ = imu_sampler.load_channels()
    sim = mp.MotionPakSimulator(model, channels, power_on_gps_ns=0)
    t = np.array([0, 1800, 3600 * 10], dtype=np.int64) * 10**9
    np.testing.assert_allclose(sim.temperature_C(t), [20.0, 20.0 + 15 * (1 - np.exp(-1)), 35.0], atol=1e-6)
    v = channels.to_volts(np.array([[0, 0, 0, 0, 0, 0, 25.0]]))
    assert v[0, 6] == pytest.approx(0.01 * (25.0 + 273.15))


def test_errors_follow_eqs_3_4_3_5_and_the_polynomials() -> None:
    rng = np.random.default_rng(3)
    e_g = dict(gyro_scale_error=rng.normal(size=3) * 1e-2, gyro_misalignment_rad=rng.normal(size=6) * 1e-2)
    e_a = dict(accel_scale_error=rng.normal(size=3) * 1e-2, accel_misalignment_rad=rng.normal(size=6) * 1e-2)
    poly_g = rng.normal(size=(3, 2)) * 1e-3
    model = mp.MotionPakModel(**e_g, **e_a, gyro_drift_poly=poly_g, temp_ambient_C=30.0)
    sim = mp.MotionPakSimulator(model, cp.ChannelCalibration(np.ones(7), np.zeros(7)))
    omega = rng.normal(size=(5, 3))
    f = rng.normal(size=(5, 3))
    out = sim.sample_units(np.arange(5, dtype=np.int64) * T_NS, omega, f)
    eg = cp.error_matrix(e_g["gyro_scale_error"], e_g["gyro_misalignment_rad"])
    ea = cp.error_matrix(e_a["accel_scale_error"], e_a["accel_misalignment_rad"])
    drift = poly_g[:, 0] + poly_g[:, 1] * (30.0 - 25.0)
    np.testing.assert_allclose(out[:, :3], omega @ (np.eye(3) + eg).T + drift, atol=1e-15)
    np.testing.assert_allclose(out[:, 3:6], f @ (np.eye(3) + ea).T, atol=1e-15)


def test_daq_quantization_of_table_2_3() -> None:
    daq = mp.DaqConfig(10.0, 16, np.array([2.0] * 6 + [1.0]))
    assert daq.lsb_V[0] == pytest.approx(20.0 / 2 / 65536)
    q, clipped = daq.quantize(np.array([[0.00010, 0, 0, 0, 0, 4.9999, 12.0]]))
    assert clipped == 1 and q[0, 6] == pytest.approx(32767 * 20.0 / 65536)
    code = q[0, 0] / daq.lsb_V[0]
    assert abs(q[0, 0] - 0.0001) <= daq.lsb_V[0] / 2 and code == round(code)


def test_chunking_does_not_change_the_stream() -> None:
    model = imu_sim.load_motionpak_model()
    channels, daq = imu_sampler.load_channels()
    n = 3000
    ns = np.arange(n, dtype=np.int64) * T_NS
    w = np.tile([0.0, 0.0, 7e-5], (n, 1))
    f = np.tile([0.0, 0.0, 9.8], (n, 1))
    whole = mp.MotionPakSimulator(model, channels, daq).sample_volts(ns, w, f)
    sim = mp.MotionPakSimulator(model, channels, daq)
    parts = [sim.sample_volts(ns[i:i + 700], w[i:i + 700], f[i:i + 700]) for i in range(0, n, 700)]
    np.testing.assert_array_equal(np.concatenate(parts), whole)
    with pytest.raises(NavError, match="must increase across calls"):
        sim.sample_volts(ns[:5], w[:5], f[:5])


def test_shipped_defaults_respect_table_2_2() -> None:
    m = imu_sim.load_motionpak_model()
    assert np.all(np.abs(m.gyro_drift_poly[:, 0]) < 1.8 * D2R)             # bias < 1.8 deg/s
    assert np.all(np.abs(m.accel_bias_poly[:, 0]) < 12.5 * 9.80665e-3)     # zero-g bias < 12.5 mg
    assert np.all(np.abs(m.accel_bias_poly[:, 1]) < 0.1 * 9.80665e-3)      # T.C. < 0.1 mg/°C
    assert np.all(np.abs(m.gyro_scale_error) < 0.01)                        # < 1.0 %
    assert np.all(np.abs(m.gyro_misalignment_rad) < D2R)                    # < 1.0 deg
    assert np.all(np.abs(m.accel_misalignment_rad) < D2R)
    assert np.all(np.abs(m.gyro_scale_tc_per_C) < 0.0003)                  # < 0.03 %/°C
    assert np.all(np.abs(m.accel_scale_tc_per_C) < 0.0001)                 # < 0.01 %/°C
    assert np.all(m.gyro_noise_radps_per_rthz < 0.03 * D2R)                # < 0.03 deg/s/sqrt(Hz)
    np.testing.assert_allclose(m.fork_amplitude_radps / D2R, [0.4, 0.2, 0.3])


def test_bad_model_values_refused() -> None:
    with pytest.raises(NavError, match="below the Nyquist"):
        mp.MotionPakModel(fork_frequency_hz=np.array([400.0, 260.0, 260.0]))
    with pytest.raises(NavError, match="gyro_scale_error must be 3 finite numbers"):
        mp.MotionPakModel(gyro_scale_error=np.zeros(2))


def test_bias_instability_is_a_bounded_gauss_markov_process() -> None:
    sigma = 7.0 / 3600 * D2R
    model = mp.MotionPakModel(gyro_bias_gm_sigma_radps=np.full(3, sigma), bias_gm_time_constant_s=30.0,
                              sample_rate_hz=10.0, fork_frequency_hz=np.full(3, 4.0), seed=12)
    sim = mp.MotionPakSimulator(model, cp.ChannelCalibration(np.ones(7), np.zeros(7)))
    n = 300_000  # 30 000 s = 1000 time constants
    ns = np.arange(n, dtype=np.int64) * 100_000_000
    out = np.concatenate([sim.sample_units(ns[i:i + 50_000], np.zeros((50_000, 3)), np.zeros((50_000, 3)))
                          for i in range(0, n, 50_000)])[:, :3]
    assert out.std(axis=0) / sigma == pytest.approx(np.ones(3), rel=0.1)
    x = out - out.mean(axis=0)
    lag = 300  # one time constant at 10 Hz
    rho = (x[:-lag] * x[lag:]).mean(axis=0) / x.var(axis=0)
    assert rho == pytest.approx(np.full(3, np.exp(-1.0)), abs=0.12)


def test_shipped_bias_instability_inside_table_2_2_short_term() -> None:
    """Change over 100 s of the shipped process: sigma sqrt(2 (1 - exp(-100/tau))) < 0.005 deg/s."""
    m = imu_sim.load_motionpak_model()
    change = m.gyro_bias_gm_sigma_radps * np.sqrt(2 * (1 - np.exp(-100.0 / m.bias_gm_time_constant_s)))
    assert np.all(change / D2R < 0.005)
    total = np.hypot(m.gyro_bias_gm_sigma_radps, m.gyro_turn_on_sigma_radps) / D2R * 3600
    np.testing.assert_allclose(total, 9.9, atol=0.1)  # §3.2.3: 10 deg/h after compensation
