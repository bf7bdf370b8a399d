"""Parameter files of the inertial core: specifications and loaders into the nav types.

The ParamSpec lists live here, next to the loaders that consume them, rather than in
``insgps_ros.nav``: the navigation core may not import the I/O layer (one-way dependencies,
../shared/DESIGN.md). Files (ROS 2 params-file format, units in the key names):

    config/motionpak.yaml     imu_channels (volts -> units, DAQ), motionpak_sim (sensor error model)
    config/compensation.yaml  mechanization: low-pass, averaging, temperature polynomials, eqs. 3.4/3.5
    config/strapdown.yaml     mechanization: coning/sculling
    config/alignment.yaml     alignment: static detection, levelling, heading from GPS velocity

Degrees, percent, mg and deg/h in the files become SI and radians here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from insgps_ros.nav.alignment import AlignmentConfig
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.imu.compensation import (
    ChannelCalibration,
    LowpassDesign,
    SensorCompensation,
    error_matrix,
)
from insgps_ros.nav.imu.motionpak import DaqConfig, MotionPakModel
from insgps_ros.nav.strapdown import StrapdownConfig
from insgps_ros.params.spec import ConfigError, ParamSpec, default_config, load_params

D2R = math.pi / 180.0
MG = 9.80665e-3  # 1 mg in m/s^2 (standard gravity)
AXES = ("x", "y", "z")


def _v3(name: str, default: list[float], description: str, **kw: Any) -> ParamSpec:
    return ParamSpec(name, list, default, description, length=3, **kw)


CHANNEL_SPECS = [
    _v3("gyro_scale_V_per_dps", [0.05] * 3, "gyro output scale, V per deg/s"),
    _v3("gyro_offset_V", [0.0] * 3, "gyro null output, V"),
    _v3("accel_scale_V_per_g", [1.25] * 3, "accelerometer output scale, V per g"),
    _v3("accel_offset_V", [0.0] * 3, "accelerometer null output, V"),
    ParamSpec("g_mps2", float, 9.80665, "the g of accel_scale_V_per_g, m/s^2", minimum=9.7, maximum=9.9),
    ParamSpec("temp_scale_V_per_C", float, 0.01, "temperature channel scale, V per °C"),
    ParamSpec("temp_offset_V", float, 2.7315, "temperature channel volts at 0 °C"),
    ParamSpec("daq_range_V", float, 10.0, "DAQ bipolar input range at gain 1, V", minimum=0.1, maximum=100.0),
    ParamSpec("daq_bits", int, 16, "DAQ resolution, bits", minimum=8, maximum=24),
    ParamSpec("daq_gains", list, [2.0] * 6 + [1.0],
              "DAQ gain per channel (Table 2.3: 1, 2, 5, 10, 20, 50, 100)", length=7, minimum=1.0,
              maximum=100.0),
]


def _poly(name: str, description: str) -> ParamSpec:
    return ParamSpec(name, list, [0.0], description)


SIM_SPECS = [
    ParamSpec("seed", int, 1995, "random seed", minimum=0),
    ParamSpec("sample_rate_hz", float, 640.0, "sampling rate, Hz", minimum=1.0, maximum=100000.0),
    ParamSpec("temp_ref_C", float, 25.0, "reference temperature of the polynomials, °C"),
    *[_poly(f"gyro_drift_poly_{a}_dps", "gyro drift coefficients of (T - temp_ref_C)^k, deg/s per °C^k")
      for a in AXES],
    *[_poly(f"accel_bias_poly_{a}_mg", "accelerometer bias coefficients of (T - temp_ref_C)^k, mg per °C^k")
      for a in AXES],
    _v3("gyro_scale_error_percent", [0.0] * 3, "gyro scale factor errors, %", minimum=-10.0, maximum=10.0),
    ParamSpec("gyro_misalignment_deg", list, [0.0] * 6, "gyro misalignments of eq. 3.5, deg", length=6,
              minimum=-5.0, maximum=5.0),
    _v3("accel_scale_error_percent", [0.0] * 3, "accelerometer scale factor errors, %", minimum=-10.0,
        maximum=10.0),
    ParamSpec("accel_misalignment_deg", list, [0.0] * 6, "accelerometer misalignments of eq. 3.4, deg",
              length=6, minimum=-5.0, maximum=5.0),
    _v3("gyro_scale_tc_percent_per_C", [0.0] * 3, "gyro scale factor temperature coefficient, %/°C"),
    _v3("accel_scale_tc_percent_per_C", [0.0] * 3,
        "accelerometer scale factor temperature coefficient, %/°C"),
    _v3("gyro_g_sensitivity_dps_per_g", [0.0] * 3, "gyro g-sensitivity, deg/s per g"),
    _v3("gyro_noise_dps_per_rthz", [0.0] * 3, "gyro white noise density, deg/s/sqrt(Hz)", minimum=0.0),
    _v3("accel_noise_ug_per_rthz", [0.0] * 3, "accelerometer white noise density, ug/sqrt(Hz)", minimum=0.0),
    _v3("gyro_bias_gm_sigma_dph", [0.0] * 3, "gyro bias instability (Gauss-Markov) sigma, deg/h",
        minimum=0.0),
    _v3("accel_bias_gm_sigma_mg", [0.0] * 3, "accelerometer bias instability sigma, mg", minimum=0.0),
    ParamSpec("bias_gm_time_constant_s", float, 300.0, "bias instability correlation time, s", minimum=1.0),
    _v3("gyro_turn_on_sigma_dph", [0.0] * 3, "run-to-run gyro bias, 1 sigma, deg/h", minimum=0.0),
    _v3("accel_turn_on_sigma_mg", [0.0] * 3, "run-to-run accelerometer bias, 1 sigma, mg", minimum=0.0),
    _v3("fork_amplitude_dps", [0.0] * 3, "fork line amplitude, deg/s", minimum=0.0),
    _v3("fork_frequency_hz", [260.0] * 3, "fork line frequency, Hz", minimum=0.0),
    ParamSpec("temp_ambient_C", float, 25.0, "ambient temperature at power-on, °C", minimum=-60.0,
              maximum=100.0),
    ParamSpec("temp_rise_C", float, 0.0, "warm-up temperature rise, °C", minimum=-50.0, maximum=100.0),
    ParamSpec("temp_time_constant_s", float, 1800.0, "warm-up time constant, s", minimum=1.0),
    ParamSpec("temp_noise_C", float, 0.0, "temperature channel noise, °C", minimum=0.0),
]

COMPENSATION_SPECS = [
    ParamSpec("sample_rate_hz", float, 640.0, "raw sampling rate, Hz (§2.2)", minimum=1.0, maximum=100000.0),
    ParamSpec("lowpass_order", int, 3, "Butterworth order (§3.2.1: third order)", minimum=1, maximum=8),
    ParamSpec("lowpass_cutoff_hz", float, 25.0, "Butterworth cut-off, Hz", minimum=0.1),
    ParamSpec("average_samples", int, 10, "filtered samples averaged per output (§3.2.1: 10 -> 64 Hz)",
              minimum=1, maximum=1000),
    ParamSpec("sample_time_tolerance_us", float, 100.0,
              "a sample further than this from the nominal grid is a gap, microseconds", minimum=0.0),
    ParamSpec("temp_ref_C", float, 25.0, "reference temperature of the polynomials, °C"),
    *[_poly(f"gyro_drift_poly_{a}_dps", "gyro drift coefficients of (T - temp_ref_C)^k, deg/s per °C^k")
      for a in AXES],
    *[_poly(f"accel_bias_poly_{a}_mg", "accelerometer bias coefficients of (T - temp_ref_C)^k, mg per °C^k")
      for a in AXES],
    _v3("gyro_scale_error_percent", [0.0] * 3, "gyro scale factor errors to remove, %", minimum=-10.0,
        maximum=10.0),
    ParamSpec("gyro_misalignment_deg", list, [0.0] * 6, "gyro misalignments of eq. 3.5 to remove, deg",
              length=6, minimum=-5.0, maximum=5.0),
    _v3("accel_scale_error_percent", [0.0] * 3, "accelerometer scale factor errors to remove, %",
        minimum=-10.0, maximum=10.0),
    ParamSpec("accel_misalignment_deg", list, [0.0] * 6,
              "accelerometer misalignments of eq. 3.4 to remove, deg", length=6, minimum=-5.0, maximum=5.0),
]

STRAPDOWN_SPECS = [
    ParamSpec("coning_sculling", bool, True, "apply the two-interval coning and sculling corrections"),
]

ALIGNMENT_SPECS = [
    ParamSpec("static_window_s", float, 1.0, "window of the static detector, s", minimum=0.05),
    ParamSpec("static_gyro_std_dps", float, 0.2, "static if the gyro std in each window is below, deg/s",
              minimum=0.0),
    ParamSpec("static_accel_std_mps2", float, 0.02, "static if the accel std in each window is below, m/s^2",
              minimum=0.0),
    ParamSpec("static_min_duration_s", float, 10.0, "shortest static period used for levelling, s",
              minimum=0.0),
    ParamSpec("static_max_gps_speed_mps", float, 0.2, "with GPS velocity: static only below this speed, m/s",
              minimum=0.0),
    ParamSpec("heading_min_speed_mps", float, 2.0, "heading from GPS velocity only above this speed, m/s",
              minimum=0.0),
    ParamSpec("gps_velocity_sigma_mps", float, 0.1, "GPS horizontal velocity sigma per axis, m/s (for the "
              "heading sigma it implies)", minimum=0.0),
]


def _file(path: Path | None, name: str) -> Path:
    return default_config(name) if path is None else Path(path)


def _nav(path: Path, key: str, build: Any) -> Any:
    """Build a nav object; its NavError (a value out of its allowed set) becomes a ConfigError."""
    try:
        return build()
    except NavError as err:
        raise ConfigError(f"{path}: {key}: {err}") from err


def load_channels(path: Path | None = None) -> tuple[ChannelCalibration, DaqConfig]:
    """imu_channels of config/motionpak.yaml (or ``path``): volts -> units and the DAQ."""
    p = _file(path, "motionpak.yaml")
    v = load_params(p, "imu_channels", CHANNEL_SPECS)
    scale = np.concatenate([np.array(v["gyro_scale_V_per_dps"]) / D2R,
                            np.array(v["accel_scale_V_per_g"]) / v["g_mps2"], [v["temp_scale_V_per_C"]]])
    offset = np.concatenate([v["gyro_offset_V"], v["accel_offset_V"], [v["temp_offset_V"]]])
    channels = _nav(p, "imu_channels", lambda: ChannelCalibration(scale, offset))
    daq = _nav(p, "imu_channels",
               lambda: DaqConfig(v["daq_range_V"], v["daq_bits"], np.array(v["daq_gains"])))
    return channels, daq


def _poly_rows(v: dict[str, Any], prefix: str, unit: float, path: Path) -> np.ndarray:
    rows = [v[f"{prefix}_{a}_{'dps' if prefix.startswith('gyro') else 'mg'}"] for a in AXES]
    if not all(rows) or len(rows[0]) > 6:
        raise ConfigError(f"{path}: {prefix}_*: 1 to 6 coefficients per axis, got {rows}")
    width = max(len(r) for r in rows)
    out = np.zeros((3, width))
    for i, r in enumerate(rows):
        out[i, :len(r)] = np.array(r) * unit
    return out


def load_motionpak_model(path: Path | None = None, overrides: dict[str, Any] | None = None) -> MotionPakModel:
    """motionpak_sim of config/motionpak.yaml (or ``path``), with optional overrides of keys."""
    p = _file(path, "motionpak.yaml")
    v = load_params(p, "motionpak_sim", SIM_SPECS, overrides)
    a = np.array
    return _nav(p, "motionpak_sim", lambda: MotionPakModel(
        temp_ref_C=v["temp_ref_C"],
        gyro_drift_poly=_poly_rows(v, "gyro_drift_poly", D2R, p),
        accel_bias_poly=_poly_rows(v, "accel_bias_poly", MG, p),
        gyro_scale_error=a(v["gyro_scale_error_percent"]) / 100.0,
        gyro_misalignment_rad=a(v["gyro_misalignment_deg"]) * D2R,
        accel_scale_error=a(v["accel_scale_error_percent"]) / 100.0,
        accel_misalignment_rad=a(v["accel_misalignment_deg"]) * D2R,
        gyro_scale_tc_per_C=a(v["gyro_scale_tc_percent_per_C"]) / 100.0,
        accel_scale_tc_per_C=a(v["accel_scale_tc_percent_per_C"]) / 100.0,
        gyro_g_sensitivity_radps_per_mps2=a(v["gyro_g_sensitivity_dps_per_g"]) * D2R / 9.80665,
        gyro_noise_radps_per_rthz=a(v["gyro_noise_dps_per_rthz"]) * D2R,
        accel_noise_mps2_per_rthz=a(v["accel_noise_ug_per_rthz"]) * 1e-3 * MG,
        gyro_bias_gm_sigma_radps=a(v["gyro_bias_gm_sigma_dph"]) * D2R / 3600.0,
        accel_bias_gm_sigma_mps2=a(v["accel_bias_gm_sigma_mg"]) * MG,
        bias_gm_time_constant_s=v["bias_gm_time_constant_s"],
        gyro_turn_on_sigma_radps=a(v["gyro_turn_on_sigma_dph"]) * D2R / 3600.0,
        accel_turn_on_sigma_mps2=a(v["accel_turn_on_sigma_mg"]) * MG,
        fork_amplitude_radps=a(v["fork_amplitude_dps"]) * D2R,
        fork_frequency_hz=a(v["fork_frequency_hz"]),
        temp_ambient_C=v["temp_ambient_C"], temp_rise_C=v["temp_rise_C"],
        temp_time_constant_s=v["temp_time_constant_s"], temp_noise_C=v["temp_noise_C"],
        sample_rate_hz=v["sample_rate_hz"], seed=v["seed"]))


@dataclass(frozen=True)
class CompensationConfig:
    design: LowpassDesign
    compensation: SensorCompensation
    tolerance_ns: int


def load_compensation(path: Path | None = None,
                      overrides: dict[str, Any] | None = None) -> CompensationConfig:
    """mechanization section of config/compensation.yaml (or ``path``)."""
    p = _file(path, "compensation.yaml")
    v = load_params(p, "mechanization", COMPENSATION_SPECS, overrides)
    design = _nav(p, "mechanization", lambda: LowpassDesign(v["sample_rate_hz"], v["lowpass_cutoff_hz"],
                                                            v["lowpass_order"], v["average_samples"]))
    a = np.array
    comp = _nav(p, "mechanization", lambda: SensorCompensation(
        temp_ref_C=v["temp_ref_C"],
        gyro_drift_poly=_poly_rows(v, "gyro_drift_poly", D2R, p),
        accel_bias_poly=_poly_rows(v, "accel_bias_poly", MG, p),
        gyro_error=error_matrix(a(v["gyro_scale_error_percent"]) / 100.0,
                                a(v["gyro_misalignment_deg"]) * D2R),
        accel_error=error_matrix(a(v["accel_scale_error_percent"]) / 100.0,
                                 a(v["accel_misalignment_deg"]) * D2R)))
    return CompensationConfig(design, comp, round(v["sample_time_tolerance_us"] * 1000.0))


def load_strapdown(path: Path | None = None) -> StrapdownConfig:
    p = _file(path, "strapdown.yaml")
    v = load_params(p, "mechanization", STRAPDOWN_SPECS)
    return StrapdownConfig(coning_sculling=v["coning_sculling"])


def load_alignment(path: Path | None = None) -> AlignmentConfig:
    p = _file(path, "alignment.yaml")
    v = load_params(p, "alignment", ALIGNMENT_SPECS)
    return _nav(p, "alignment", lambda: AlignmentConfig(
        static_window_s=v["static_window_s"], static_gyro_std_radps=v["static_gyro_std_dps"] * D2R,
        static_accel_std_mps2=v["static_accel_std_mps2"], static_min_duration_s=v["static_min_duration_s"],
        static_max_gps_speed_mps=v["static_max_gps_speed_mps"],
        heading_min_speed_mps=v["heading_min_speed_mps"], gps_velocity_sigma_mps=v["gps_velocity_sigma_mps"]))


def compensation_yaml(comp: SensorCompensation, design: LowpassDesign, header: list[str],
                      tolerance_us: float = 100.0) -> str:
    """A config/compensation.yaml text for a calibration (what ``insgps imu-calibrate`` writes)."""
    def scale_misalignment(e: np.ndarray) -> tuple[list[float], list[float]]:
        k = [float(e[0, 0]) * 100.0, float(e[1, 1]) * 100.0, float(e[2, 2]) * 100.0]
        # inverse of error_matrix: theta_xy, theta_xz, theta_yx, theta_yz, theta_zx, theta_zy
        t = [-e[0, 2], e[0, 1], e[1, 2], -e[1, 0], -e[2, 1], e[2, 0]]
        return k, [float(x) / D2R for x in t]

    gk, gt = scale_misalignment(comp.gyro_error)
    ak, at = scale_misalignment(comp.accel_error)
    params: dict[str, Any] = {
        "sample_rate_hz": design.sample_rate_hz, "lowpass_order": design.order,
        "lowpass_cutoff_hz": design.cutoff_hz, "average_samples": design.average,
        "sample_time_tolerance_us": tolerance_us, "temp_ref_C": comp.temp_ref_C,
    }
    for i, a in enumerate(AXES):
        params[f"gyro_drift_poly_{a}_dps"] = [float(f"{c / D2R:.6e}") for c in comp.gyro_drift_poly[i]]
    for i, a in enumerate(AXES):
        params[f"accel_bias_poly_{a}_mg"] = [float(f"{c / MG:.6e}") for c in comp.accel_bias_poly[i]]
    params.update({"gyro_scale_error_percent": gk, "gyro_misalignment_deg": gt,
                   "accel_scale_error_percent": ak, "accel_misalignment_deg": at})
    text = "".join(f"# {line}\n" for line in header)
    return text + yaml.safe_dump({"mechanization": {"ros__parameters": params}}, sort_keys=False,
                                 default_flow_style=None, width=110)
