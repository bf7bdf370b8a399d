"""Compensation chain: filter design vs scipy and the analytic Butterworth, streaming invariance,
delay-corrected time stamps, temperature/scale/misalignment removal, feedback."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.imu import compensation as cp
from insgps_ros.nav.imu import motionpak as mp

FS = 640.0
T_NS = 1_562_500
DESIGN = cp.LowpassDesign()


def _tone_through_chain(freq_hz: float, amplitude: float, seconds: float = 8.0) -> tuple[float, float]:
    """Feed a sine into the streaming chain; fit the tone at its alias in the 64 Hz output.

    Returns (output amplitude, alias frequency).
    """
    n = int(seconds * FS)
    t = np.arange(n) / FS
    x = np.zeros((n, 7))
    x[:, 0] = amplitude * np.sin(2 * np.pi * freq_hz * t + 0.3)
    out = cp.LowpassAverager(DESIGN).process(0, x)
    y = out.values[64:, 0]  # skip the first second (start transient of a non-constant input)
    tt = (out.gps_ns_end[64:] / 1e9)
    fs_out = 64.0
    alias = abs(freq_hz - round(freq_hz / fs_out) * fs_out)
    w = 2 * np.pi * alias * tt
    basis = np.column_stack([np.sin(w), np.cos(w), np.ones_like(tt)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return float(np.hypot(coef[0], coef[1])), alias


def test_design_is_scipy_butterworth_and_matches_the_analytic_magnitude() -> None:
    b, a = signal.butter(3, 25.0, fs=FS)  # scipy's own design, transfer-function form
    grid = np.linspace(0.0, 319.0, 400)
    _, h_tf = signal.freqz(b, a, worN=grid, fs=FS)
    _, h_sos = signal.sosfreqz(DESIGN.sos, worN=grid, fs=FS)
    np.testing.assert_allclose(h_sos, h_tf, rtol=1e-9, atol=1e-12)
    # Bilinear Butterworth: |H|^2 = 1 / (1 + (tan(pi f/fs) / tan(pi fc/fs))^(2N))
    f = np.array([0.5, 2.0, 5.0, 10.0, 25.0, 32.0, 100.0, 260.0])
    analytic = 1.0 / np.sqrt(1.0 + (np.tan(np.pi * f / FS) / np.tan(np.pi * 25.0 / FS)) ** 6)
    _, h = signal.sosfreqz(DESIGN.sos, worN=f, fs=FS)
    np.testing.assert_allclose(np.abs(h), analytic, rtol=1e-9, atol=1e-14)
    assert np.abs(h[2]) == pytest.approx(1.0, abs=1e-4)   # 5 Hz (vehicle dynamics) passes
    assert abs(float(np.abs(h[4])) - 2 ** -0.5) < 1e-9    # -3 dB at the cut-off


def test_dc_group_delay_formula_against_scipy() -> None:
    _, gd = signal.group_delay(signal.sos2tf(DESIGN.sos), w=[1e-6], fs=FS)
    assert DESIGN.delay_samples == pytest.approx(float(gd[0]), rel=1e-6)
    assert DESIGN.delay_ns == 12_668_415  # 8.1078 samples at 25 Hz cut-off
    assert DESIGN.end_offset_ns == round(9.5 * T_NS) - DESIGN.delay_ns


@pytest.mark.parametrize("freq_hz", [1.0, 5.0, 12.0, 20.0])
def test_passband_tones_match_the_designed_response(freq_hz: float) -> None:
    amp, _ = _tone_through_chain(freq_hz, 1.0)
    assert amp == pytest.approx(float(cp.frequency_response(DESIGN, np.array([freq_hz]))[0]), rel=2e-3)


@pytest.mark.parametrize(("axis", "freq_hz", "amp_dps"), [(0, 259.0, 0.4), (1, 261.0, 0.2), (2, 262.5, 0.3)])
def test_fork_lines_attenuated_at_least_40_db_at_64_hz(axis: int, freq_hz: float, amp_dps: float) -> None:
    amp, alias = _tone_through_chain(freq_hz, amp_dps)
    measured_db = 20 * np.log10(amp_dps / amp)
    assert alias < 8.0                        # the lines fold to a few Hz at 64 Hz output
    assert measured_db > 40.0
    assert measured_db == pytest.approx(cp.attenuation_db(DESIGN, freq_hz), abs=1.0)
    assert cp.attenuation_db(DESIGN, 260.0) > 90.0


def test_ramp_comes_out_at_its_true_mean_over_the_stamped_interval() -> None:
    """The delay correction of the stamps: a ramp's output equals the ramp at the interval middle."""
    n = 6400
    t0_ns = 1_000_000_000_000
    t = (t0_ns + np.arange(n) * T_NS) / 1e9
    x = np.zeros((n, 7))
    x[:, 3] = 0.7 * (t - t[0]) + 2.0
    out = cp.LowpassAverager(DESIGN).process(t0_ns, x)
    mid_s = (out.gps_ns_end - out.dt_ns / 2) / 1e9
    expected = 0.7 * (mid_s - t[0]) + 2.0
    np.testing.assert_allclose(out.values[64:, 3], expected[64:], rtol=0, atol=1e-9)
    # Without the delay term the stamps would be 12.7 ms late: 8.9e-3 off on this ramp.
    assert np.abs(out.values[64:, 3] - (expected[64:] + 0.7 * DESIGN.delay_ns / 1e9)).min() > 8e-3


def _reference_record(n: int = 3000) -> np.ndarray:
    rng = np.random.default_rng(7)
    return rng.normal(size=(n, 7)) + np.arange(7)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(1, 400), min_size=1, max_size=30))
def test_block_size_invariance_bitwise(sizes: list[int]) -> None:
    x = _reference_record(2000)
    whole = cp.LowpassAverager(DESIGN).process(0, x)
    chunked = cp.LowpassAverager(DESIGN)
    parts, i = [], 0
    for size in itertools.cycle(sizes):
        if i >= len(x):
            break
        parts.append(chunked.process(i * T_NS, x[i:i + size]))
        i += size
    values = np.concatenate([p.values for p in parts])
    ends = np.concatenate([p.gps_ns_end for p in parts])
    np.testing.assert_array_equal(values, whole.values)
    np.testing.assert_array_equal(ends, whole.gps_ns_end)


def test_sample_by_sample_equals_one_block() -> None:
    x = _reference_record(1000)
    whole = cp.LowpassAverager(DESIGN).process(0, x)
    one = cp.LowpassAverager(DESIGN)
    parts = [one.process(i * T_NS, x[i:i + 1]) for i in range(len(x))]
    np.testing.assert_array_equal(np.concatenate([p.values for p in parts]), whole.values)


def test_gaps_are_refused_and_reset_restarts() -> None:
    avg = cp.LowpassAverager(DESIGN)
    x = _reference_record(100)
    avg.process(0, x[:50])
    gap = r"gap in the samples: expected GPS ns 78125000, got 79687500 \(\+1.00 samples\)"
    with pytest.raises(NavError, match=gap):
        avg.process(51 * T_NS, x[51:])
    avg.process(50 * T_NS + 20_000, x[50:60])  # 20 us of jitter is within tolerance
    assert avg.next_sample_ns == 60 * T_NS
    avg.reset()
    out = avg.process(10**12, x)
    assert out.gps_ns_end[0] == 10**12 + DESIGN.end_offset_ns
    with pytest.raises(NavError, match="non-finite sample at GPS ns 1000003125000"):
        bad = np.where(np.arange(700)[:, None] == 2, np.nan, x[:1].repeat(700, 0))
        cp.LowpassAverager(DESIGN).process(10**12, bad)
    with pytest.raises(NavError, match=r"must be \(n, 7\)"):
        avg.process(0, np.zeros((3, 6)))


def test_error_matrix_layout_of_eq_3_4() -> None:
    e = cp.error_matrix(np.array([1, 2, 3]) * 1e-3, np.array([10, 20, 30, 40, 50, 60]) * 1e-4)
    expected = np.array([[1e-3, 20e-4, -10e-4], [-40e-4, 2e-3, 30e-4], [60e-4, -50e-4, 3e-3]])
    np.testing.assert_allclose(e, expected)


def test_compensation_removes_the_modelled_errors_exactly() -> None:
    """Sensor model with temperature polynomials, eqs. 3.4/3.5 errors and no noise -> compensate with
    the same numbers -> the true rates (the 64 Hz mean of a constant is exact)."""
    rng = np.random.default_rng(11)
    model = mp.MotionPakModel(
        temp_ref_C=25.0, gyro_drift_poly=rng.normal(size=(3, 3)) * [1e-2, 1e-4, 1e-6],
        accel_bias_poly=rng.normal(size=(3, 3)) * [5e-2, 1e-3, 1e-5],
        gyro_scale_error=rng.normal(size=3) * 5e-3, gyro_misalignment_rad=rng.normal(size=6) * 5e-3,
        accel_scale_error=rng.normal(size=3) * 2e-3, accel_misalignment_rad=rng.normal(size=6) * 4e-3,
        temp_ambient_C=18.0, temp_rise_C=12.0, temp_time_constant_s=20.0)
    channels = cp.ChannelCalibration(np.array([2.86] * 3 + [0.127] * 3 + [0.01]),
                                     np.array([0.01, -0.02, 0.0, 0.1, 0.0, -0.1, 2.7315]))
    sim = mp.MotionPakSimulator(model, channels)
    n = 6400
    ns = np.arange(n, dtype=np.int64) * T_NS
    omega = np.tile([0.1, -0.2, 0.05], (n, 1))
    f = np.tile([0.3, 1.0, 9.7], (n, 1))
    volts = sim.sample_volts(ns, omega, f)
    comp = cp.SensorCompensation(25.0, model.gyro_drift_poly, model.accel_bias_poly,
                                 cp.error_matrix(model.gyro_scale_error, model.gyro_misalignment_rad),
                                 cp.error_matrix(model.accel_scale_error, model.accel_misalignment_rad))
    chain = cp.ImuCompensator(DESIGN, comp, channels)
    out = chain.process(0, volts)
    # Temperature moves (12 °C over 20 s): allow the polynomial's curvature over one 1/64 s interval.
    np.testing.assert_allclose(out.omega_ib_b[64:], omega[: len(out) - 64], atol=2e-9)
    np.testing.assert_allclose(out.f_b[64:], f[: len(out) - 64], atol=2e-8)
    true_temp = sim.temperature_C(out.gps_ns_end - out.dt_ns // 2)
    np.testing.assert_allclose(out.temp_C[64:], true_temp[64:], atol=2e-4)
    # Feedback estimates are subtracted last, in body axes.
    chain.gyro_drift_b = np.array([1e-4, 2e-4, 3e-4])
    chain.accel_bias_b = np.array([-1e-3, 0.0, 2e-3])
    more = chain.process(n * T_NS, sim.sample_volts(ns + n * T_NS, omega, f))
    np.testing.assert_allclose(more.omega_ib_b, omega[: len(more)] - chain.gyro_drift_b, atol=2e-9)
    np.testing.assert_allclose(more.f_b, f[: len(more)] - chain.accel_bias_b, atol=2e-8)
    again = cp.compensate(chain.last_averaged, comp, channels, chain.gyro_drift_b, chain.accel_bias_b)
    np.testing.assert_array_equal(again.f_b, more.f_b)


def test_bad_designs_and_calibrations_refused() -> None:
    with pytest.raises(NavError, match=r"cutoff_hz 400\.0 must be in"):
        cp.LowpassDesign(cutoff_hz=400.0)
    with pytest.raises(NavError, match="no whole-ns period"):
        cp.LowpassDesign(sample_rate_hz=700.0)
    with pytest.raises(NavError, match="zero scale"):
        cp.ChannelCalibration(np.zeros(7), np.zeros(7))
    with pytest.raises(NavError, match="3x3 matrix of small errors"):
        cp.SensorCompensation(gyro_error=np.eye(3))
