"""Tunables of the integration filter, in SI units (config/ekf.yaml holds them with units in the keys).

Where each default comes from:

- Sensor noise: the MotionPak white noise of config/motionpak.yaml (gyro 0.0075 deg/s/sqrt(Hz),
  accelerometer 60 ug/sqrt(Hz), derived from the §2.3 static scatter). After the low-pass and the
  10:1 average the density below a few Hz is unchanged, so these are the random-walk densities of
  the 64 Hz rates.
- Residual sensor errors: the §3.2.3 accuracy after compensation, 10 deg/h and 1 mg, as the
  stationary sigma of first-order Gauss-Markov processes. The thesis models them as random walks
  (§5.3.1); a Gauss-Markov process with a correlation time of many minutes behaves like one over
  a run and keeps the variance bounded. The correlation time is a tuning value (NEES).
- Gyro scale factor left after calibration (the calibration's scale factors hold at one
  temperature; Table 2.2: temperature coefficient < 0.03 %/°C, read as 2 sigma, over the ~15 °C
  warm-up of fig. 2.6: 0.2 %), a random constant over a turn that the 15 states do not estimate.
  Its heading error is the scale error times the angle turned, s * dtheta; without a state it is
  process noise on the attitude proportional to the rotation rate, a random walk in the angle
  turned: PSD sigma_s^2 * theta_c * |omega_i| per body axis i (rad^2/s), so that over a rotation of
  theta_c (a street corner, 90 deg) the variance added equals the constant scale error's
  (sigma_s theta_c)^2 (error_model.noise_psd).
- Receiver clock (single-receiver mode): a TCXO, white frequency noise h0 = 2e-19 and random-walk
  frequency h-2 = 2e-20 (as config/gnss.yaml gnss_simulation), as range: q = c^2 h.
- Gates: 3 sigma per measurement type (eq. 5.20).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.errors import NavError

FloatArray = npt.NDArray[np.float64]
_D2R = math.pi / 180.0
_G0 = 9.80665
SPEED_OF_LIGHT_MPS = 299_792_458.0


@dataclass(frozen=True)
class FilterConfig:
    """Integration filter settings (SI units; config/ekf.yaml in degrees, mg, deg/h)."""

    # process noise: white noise densities of the 64 Hz rates
    gyro_noise_radps_per_rthz: float = 0.0075 * _D2R
    accel_noise_mps2_per_rthz: float = 60e-6 * _G0
    # residual sensor errors after compensation (Gauss-Markov: stationary sigma, correlation time)
    gyro_drift_sigma_radps: float = 10.0 * _D2R / 3600.0
    gyro_drift_time_constant_s: float = 600.0  # config/ekf.yaml: driving noise of the bias instability
    accel_bias_sigma_mps2: float = 1e-3 * _G0
    accel_bias_time_constant_s: float = 1800.0
    # unestimated gyro scale factor: random walk in the angle turned (module docstring)
    gyro_scale_factor_sigma: float = 2e-3
    gyro_scale_factor_correlation_rad: float = 90.0 * _D2R
    # receiver clock as range (single-receiver mode): white frequency and random-walk frequency
    clock_bias_psd_m2ps: float = SPEED_OF_LIGHT_MPS**2 * 2e-19 / 2.0
    clock_drift_psd_m2ps3: float = SPEED_OF_LIGHT_MPS**2 * 2.0 * math.pi**2 * 2e-20
    # initial uncertainty
    initial_position_sigma_m: float = 3.0
    initial_velocity_sigma_mps: float = 0.3
    initial_tilt_sigma_rad: float = 1.0 * _D2R
    initial_heading_sigma_rad: float = 30.0 * _D2R  # heading not known yet (alignment pending)
    heading_from_track_sigma_rad: float = 5.0 * _D2R  # heading from the GPS track (sideslip, crab)
    initial_clock_sigma_m: float = 1.0e5
    initial_clock_drift_sigma_mps: float = 100.0
    # measurements
    lever_arm_b_m: FloatArray = field(default_factory=lambda: np.zeros(3))
    dd_pseudorange_sigma_scale: float = 1.0  # on the DD covariance of config/gnss.yaml
    dd_range_rate_sigma_scale: float = 1.0
    pseudorange_sigma_m: float = 3.0  # undifferenced (broadcast orbit/clock/iono left)
    range_rate_sigma_mps: float = 0.05
    heading_sigma_floor_rad: float = 0.05 * _D2R
    heading_merge_s: float = 0.02                        # a heading this close to a GPS epoch joins it
    position_sigma_floor_m: float = 0.02  # loosely coupled receiver fixes
    velocity_sigma_floor_mps: float = 0.01
    gate_dd_pseudorange: float = 3.0  # eq. 5.20, in sigmas, per type
    gate_dd_range_rate: float = 3.0
    gate_pseudorange: float = 3.0
    gate_range_rate: float = 3.0
    gate_heading: float = 3.0
    gate_position: float = 3.0
    gate_velocity: float = 3.0
    gate_max_rejected: int = 2                           # satellites (rows) per epoch and type
    # epochs without a measurement still store the covariance at least this often (smoother)
    max_propagation_interval_s: float = 1.0
    # all rows rejected at this many consecutive epochs: position/velocity reset from GNSS
    rejected_epochs_before_reset: int = 5
    # post-mission second pass: joins the first pass once both agree, at least splice_min_s after
    # the alignment, for splice_epochs epochs in a row, within this Mahalanobis distance (9 states)
    splice_min_s: float = 60.0
    splice_epochs: int = 10
    splice_max_mahalanobis: float = 0.5
    # the first pass keeps the prepared GNSS epochs (for the second pass to read the same ones) up
    # to this long after its alignment; a second pass not joined by then prepares the later epochs
    # again at its own position (memory: ~0.45 MB per minute of 1 Hz DD epochs kept)
    second_pass_cache_s: float = 600.0
    # moving-base heading alignment (yaw_gsf.py)
    gsf_models: int = 8
    gsf_converged_sigma_rad: float = 3.0 * _D2R
    gsf_reset_margin: float = 3.0  # reset when |main - gsf| > this x combined sigma
    gsf_min_reset_difference_rad: float = 10.0 * _D2R
    gsf_velocity_sigma_floor_mps: float = 0.1
    gsf_tilt_sigma_rad: float = 0.5 * _D2R
    gsf_min_speed_mps: float = 2.0

    def __post_init__(self) -> None:
        arm = np.array(self.lever_arm_b_m, dtype=np.float64).reshape(-1)
        if arm.shape != (3,) or not np.all(np.isfinite(arm)):
            raise NavError(
                f"filter config: lever_arm_b_m must be 3 finite numbers, got {self.lever_arm_b_m!r}"
            )
        arm.flags.writeable = False
        object.__setattr__(self, "lever_arm_b_m", arm)
        for name in (
            "gyro_drift_time_constant_s",
            "accel_bias_time_constant_s",
            "gyro_scale_factor_correlation_rad",
            "max_propagation_interval_s",
            "initial_position_sigma_m",
            "initial_velocity_sigma_mps",
            "initial_tilt_sigma_rad",
            "initial_heading_sigma_rad",
            "heading_from_track_sigma_rad",
            "pseudorange_sigma_m",
            "range_rate_sigma_mps",
            "dd_pseudorange_sigma_scale",
            "dd_range_rate_sigma_scale",
            "gsf_converged_sigma_rad",
            "gsf_velocity_sigma_floor_mps",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise NavError(f"filter config: {name} {value!r} must be a positive number")
        if not (math.isfinite(self.gyro_scale_factor_sigma) and self.gyro_scale_factor_sigma >= 0.0):
            raise NavError(
                f"filter config: gyro_scale_factor_sigma {self.gyro_scale_factor_sigma!r} must be >= 0"
            )
        for name in (
            "gate_dd_pseudorange",
            "gate_dd_range_rate",
            "gate_pseudorange",
            "gate_range_rate",
            "gate_heading",
            "gate_position",
            "gate_velocity",
        ):
            if not getattr(self, name) > 0.0:
                raise NavError(f"filter config: {name} {getattr(self, name)!r} must be > 0 (sigmas)")
        if self.gsf_models < 3:
            raise NavError(f"filter config: gsf_models {self.gsf_models} must be >= 3")

    @property
    def gyro_scale_psd_rad(self) -> float:
        """sigma_s^2 theta_c (rad): attitude noise PSD per rad/s of rotation rate (module docstring)."""
        return self.gyro_scale_factor_sigma**2 * self.gyro_scale_factor_correlation_rad

    def gate(self, kind: str) -> float:
        """The eq. 5.20 gate (sigmas) of a measurement type."""
        try:
            return float(getattr(self, f"gate_{kind}"))
        except AttributeError as err:
            raise NavError(f"filter config: no gate for measurement type {kind!r}") from err
