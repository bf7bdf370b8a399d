"""Temperature calibration: recover the simulator's polynomials from a static warm-up record."""

from __future__ import annotations

import math

import numpy as np
import pytest

from insgps_ros.nav import attitude as att
from insgps_ros.nav import trajectory as tr
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.imu import calibration as cal
from insgps_ros.nav.imu import compensation as cp
from insgps_ros.nav.imu import motionpak as mp

D2R = math.pi / 180
MG = 9.80665e-3


def _static_record(model: mp.MotionPakModel, minutes: float) -> tuple[np.ndarray, tr.Trajectory]:
    traj = tr.static_trajectory(minutes * 60.0, heading_deg=30.0)
    sim = mp.MotionPakSimulator(model, cp.ChannelCalibration(np.ones(7), np.zeros(7)))
    avg = cp.LowpassAverager(cp.LowpassDesign())
    parts = [avg.process(int(ns[0]), x).values for ns, x in mp.simulate(traj, sim, volts=False)]
    return np.concatenate(parts), traj


@pytest.mark.parametrize(("noise", "gyro_tol_dph", "accel_tol_mg"), [(0.0, 1e-3, 1e-5), (1.0, 15.0, 0.1)])
def test_fit_recovers_the_polynomials_and_applies_eqs_3_4_3_5(noise: float, gyro_tol_dph: float,
                                                              accel_tol_mg: float) -> None:
    """6 min warm-up over 20 °C. Without noise the fit is exact; with the MotionPak noise (64 Hz
    scatter ~175 deg/h, 0.4 mg) the fitted curves stay within 15 deg/h and 0.1 mg of the model
    over the calibrated range (measured 8-9 deg/h at the range ends, 1 deg/h in the middle)."""
    rng = np.random.default_rng(21)
    gyro_poly = np.column_stack([[0.9, -0.6, 1.2], [0.012, -0.008, 0.015], [-2e-4, 1.5e-4, 3e-4]]) * D2R
    accel_poly = np.column_stack([[6.0, -4.0, 9.0], [0.08, -0.06, 0.09], [1e-3, -8e-4, 1.2e-3]]) * MG
    e_g = dict(gyro_scale_error=rng.normal(size=3) * 5e-3, gyro_misalignment_rad=rng.normal(size=6) * 5e-3)
    e_a = dict(accel_scale_error=rng.normal(size=3) * 2e-3, accel_misalignment_rad=rng.normal(size=6) * 5e-3)
    model = mp.MotionPakModel(gyro_drift_poly=gyro_poly, accel_bias_poly=accel_poly, **e_g, **e_a,
                              gyro_noise_radps_per_rthz=np.full(3, noise * 0.0075 * D2R),
                              accel_noise_mps2_per_rthz=np.full(3, noise * 60e-6 * 9.80665),
                              temp_ambient_C=15.0, temp_rise_C=20.0, temp_time_constant_s=90.0, seed=4)
    values, traj = _static_record(model, 6.0)
    truth = traj.sample(np.array([0.0]))
    yaw = att.yaw_from_heading(truth.heading_rad[0])
    dcm = att.dcm_l_b_from_euler(truth.roll_rad[0], truth.pitch_rad[0], yaw)
    eg = cp.error_matrix(e_g["gyro_scale_error"], e_g["gyro_misalignment_rad"])
    ea = cp.error_matrix(e_a["accel_scale_error"], e_a["accel_misalignment_rad"])
    res = cal.fit_static(values[:, 6], values[:, :3], values[:, 3:6], dcm, truth.lat_rad[0],
                         truth.height_m[0], 2, 25.0, eg, ea)
    assert res.temp_range_C[1] - res.temp_range_C[0] > 15.0
    grid = np.linspace(res.temp_range_C[0], res.temp_range_C[1], 50)
    model_drift = np.stack([np.polyval(gyro_poly[i, ::-1], grid - 25.0) for i in range(3)], axis=1)
    model_bias = np.stack([np.polyval(accel_poly[i, ::-1], grid - 25.0) for i in range(3)], axis=1)
    assert np.abs(res.compensation.gyro_drift(grid) - model_drift).max() / D2R * 3600 < gyro_tol_dph
    assert np.abs(res.compensation.accel_bias(grid) - model_bias).max() / MG < accel_tol_mg
    np.testing.assert_array_equal(res.compensation.gyro_error, eg)


def test_refuses_a_record_without_temperature_change() -> None:
    model = mp.MotionPakModel(temp_ambient_C=25.0, temp_rise_C=0.0)
    values, _ = _static_record(model, 0.2)
    with pytest.raises(NavError, match=r"temperature spans only 0\.000 °C"):
        cal.fit_static(values[:, 6], values[:, :3], values[:, 3:6], np.eye(3), 0.9, 1000.0, 2)
    res = cal.fit_static(values[:, 6], values[:, :3], values[:, 3:6], np.eye(3), 0.9, 1000.0, 0)
    assert res.compensation.gyro_drift_poly.shape == (3, 1)
