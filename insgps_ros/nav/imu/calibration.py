"""Temperature calibration from static data (§3.2.2: "modelled for each inertial sensor using a
curve fitting approach").

The unit stands still in a known attitude C_b^l at a known latitude and height while it warms up
(fig. 2.6). What each sensor should read is then known exactly: the Earth rate
omega_ib^b = C_l^b omega_ie^l and the specific force f^b = -C_l^b g^l (normal gravity). With the
scale-factor/misalignment matrices E of eqs. 3.4, 3.5 from a lab calibration, the sensor model
omega~ = (I + E_g) omega + d(T) gives the drift samples d = omega~ - (I + E_g) omega (likewise the
accelerometer bias), and a least-squares polynomial in (T - temp_ref_C) is fitted per sensor.
Inputs are the 64 Hz low-passed means in engineering units (rad/s, m/s^2, °C), body axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import earth
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.imu.compensation import SensorCompensation

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class CalibrationResult:
    compensation: SensorCompensation
    gyro_residual_rms_radps: FloatArray    # per axis, after removing the fitted polynomial
    accel_residual_rms_mps2: FloatArray
    temp_range_C: tuple[float, float]
    samples: int


def _fit(x: FloatArray, y: FloatArray, degree: int) -> tuple[FloatArray, FloatArray]:
    """Ascending coefficients per column of y, and residual rms per column."""
    # Scale x to [-1, 1] for conditioning, then convert back to powers of x.
    span = max(float(np.abs(x).max()), 1e-9)
    u = x / span
    vander = np.vander(u, degree + 1, increasing=True)
    coef_u, *_ = np.linalg.lstsq(vander, y, rcond=None)
    resid = y - vander @ coef_u
    coef = coef_u / (span ** np.arange(degree + 1))[:, None]
    return coef.T, np.sqrt(np.mean(resid**2, axis=0))


def fit_static(temp_C: FloatArray, omega_meas_b: FloatArray, f_meas_b: FloatArray, dcm_l_b: FloatArray,
               lat_rad: float, height_m: float, degree: int = 2, temp_ref_C: float = 25.0,
               gyro_error: FloatArray | None = None, accel_error: FloatArray | None = None,
               min_temp_span_C: float = 1.0) -> CalibrationResult:
    """Fit gyro drift and accelerometer bias polynomials of temperature from a static record.

    Refuses (NavError) records whose temperature span is below ``min_temp_span_C`` for degree > 0:
    the polynomial would be extrapolation.
    """
    temp = np.asarray(temp_C, dtype=np.float64)
    omega = np.asarray(omega_meas_b, dtype=np.float64)
    f = np.asarray(f_meas_b, dtype=np.float64)
    n = len(temp)
    if omega.shape != (n, 3) or f.shape != (n, 3):
        raise NavError(f"calibration: shapes temp {temp.shape}, gyro {omega.shape}, accel {f.shape} differ")
    if not 0 <= degree <= 5:
        raise NavError(f"calibration: degree {degree} not allowed; 0..5")
    if n < 10 * (degree + 1):
        raise NavError(f"calibration: {n} samples are too few for degree {degree}")
    span = float(temp.max() - temp.min())
    if degree > 0 and span < min_temp_span_C:
        raise NavError(f"calibration: temperature spans only {span:.3f} °C (< {min_temp_span_C} °C); "
                       "record the warm-up or use degree 0")
    e_g = np.zeros((3, 3)) if gyro_error is None else np.asarray(gyro_error, dtype=np.float64)
    e_a = np.zeros((3, 3)) if accel_error is None else np.asarray(accel_error, dtype=np.float64)
    c_b_l = np.asarray(dcm_l_b, dtype=np.float64).T
    omega_true = c_b_l @ earth.omega_ie_l(lat_rad)
    f_true = -c_b_l @ earth.normal_gravity_l(lat_rad, height_m)
    drift = omega - (np.eye(3) + e_g) @ omega_true
    bias = f - (np.eye(3) + e_a) @ f_true
    x = temp - temp_ref_C
    gyro_poly, gyro_rms = _fit(x, drift, degree)
    accel_poly, accel_rms = _fit(x, bias, degree)
    comp = SensorCompensation(temp_ref_C, gyro_poly, accel_poly, e_g, e_a)
    return CalibrationResult(comp, gyro_rms, accel_rms, (float(temp.min()), float(temp.max())), n)
