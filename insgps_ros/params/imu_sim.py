"""Offline tool ``imu_sim`` (config/imu_sim.yaml): the simulated MotionPak's error model.

Builds :class:`insgps_ros.nav.imu.motionpak.MotionPakModel` (SI units); the volts it produces go
through the channel calibration of config/imu_sampler.yaml.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from insgps_ros.nav.imu.motionpak import MotionPakModel
from insgps_ros.params.files import config_path
from insgps_ros.params.mechanization import poly_rows
from insgps_ros.params.spec import Params, ParamSpec, build_nav, load_node
from insgps_ros.params.units import AXES, D2R, DPH, MG, STANDARD_GRAVITY_MPS2

NODE = "imu_sim"
FILE = "imu_sim.yaml"


def _v3(
    name: str, unit: str, description: str, minimum: float | None = None, maximum: float | None = None
) -> ParamSpec:
    return ParamSpec(name, list, unit, description, minimum, maximum, length=3)


SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("seed", int, "", "random seed", 0),
    ParamSpec("sample_rate_hz", float, "Hz", "sampling rate", 1.0, 100000.0),
    ParamSpec("temp_ref_C", float, "°C", "reference temperature of the polynomials"),
    *(
        ParamSpec(
            f"gyro_drift_poly_{a}_dps",
            list,
            "deg/s per °C^k",
            f"gyro {a} drift, coefficients of (T - temp_ref_C)^k",
        )
        for a in AXES
    ),
    *(
        ParamSpec(
            f"accel_bias_poly_{a}_mg",
            list,
            "mg per °C^k",
            f"accelerometer {a} bias, coefficients of (T - temp_ref_C)^k",
        )
        for a in AXES
    ),
    _v3("gyro_scale_error_percent", "%", "gyro scale factor errors", -10.0, 10.0),
    ParamSpec("gyro_misalignment_deg", list, "deg", "gyro misalignments of eq. 3.5", -5.0, 5.0, length=6),
    _v3("accel_scale_error_percent", "%", "accelerometer scale factor errors", -10.0, 10.0),
    ParamSpec(
        "accel_misalignment_deg", list, "deg", "accelerometer misalignments of eq. 3.4", -5.0, 5.0, length=6
    ),
    _v3("gyro_scale_tc_percent_per_C", "%/°C", "gyro scale factor temperature coefficient"),
    _v3("accel_scale_tc_percent_per_C", "%/°C", "accelerometer scale factor temperature coefficient"),
    _v3("gyro_g_sensitivity_dps_per_g", "deg/s per g", "gyro g-sensitivity"),
    _v3("gyro_noise_dps_per_rthz", "deg/s/sqrt(Hz)", "gyro white noise density", 0.0),
    _v3("accel_noise_ug_per_rthz", "ug/sqrt(Hz)", "accelerometer white noise density", 0.0),
    _v3("gyro_bias_gm_sigma_dph", "deg/h", "gyro bias instability (Gauss-Markov) sigma", 0.0),
    _v3("accel_bias_gm_sigma_mg", "mg", "accelerometer bias instability sigma", 0.0),
    ParamSpec("bias_gm_time_constant_s", float, "s", "bias instability correlation time", 1.0),
    _v3("gyro_turn_on_sigma_dph", "deg/h", "run-to-run gyro bias, 1 sigma", 0.0),
    _v3("accel_turn_on_sigma_mg", "mg", "run-to-run accelerometer bias, 1 sigma", 0.0),
    _v3("fork_amplitude_dps", "deg/s", "fork line amplitude", 0.0),
    _v3("fork_frequency_hz", "Hz", "fork line frequency", 0.0),
    ParamSpec("temp_ambient_C", float, "°C", "ambient temperature at power-on", -60.0, 100.0),
    ParamSpec("temp_rise_C", float, "°C", "warm-up temperature rise", -50.0, 100.0),
    ParamSpec("temp_time_constant_s", float, "s", "warm-up time constant", 1.0),
    ParamSpec("temp_noise_C", float, "°C", "temperature channel noise", 0.0),
)


def build(p: Params) -> MotionPakModel:
    def a(name: str) -> np.ndarray:
        return np.array(p.numbers(name))

    return build_nav(
        p,
        lambda: MotionPakModel(
            temp_ref_C=p.number("temp_ref_C"),
            gyro_drift_poly=poly_rows(p, "gyro_drift_poly", "dps", D2R),
            accel_bias_poly=poly_rows(p, "accel_bias_poly", "mg", MG),
            gyro_scale_error=a("gyro_scale_error_percent") / 100.0,
            gyro_misalignment_rad=a("gyro_misalignment_deg") * D2R,
            accel_scale_error=a("accel_scale_error_percent") / 100.0,
            accel_misalignment_rad=a("accel_misalignment_deg") * D2R,
            gyro_scale_tc_per_C=a("gyro_scale_tc_percent_per_C") / 100.0,
            accel_scale_tc_per_C=a("accel_scale_tc_percent_per_C") / 100.0,
            gyro_g_sensitivity_radps_per_mps2=a("gyro_g_sensitivity_dps_per_g") * D2R / STANDARD_GRAVITY_MPS2,
            gyro_noise_radps_per_rthz=a("gyro_noise_dps_per_rthz") * D2R,
            accel_noise_mps2_per_rthz=a("accel_noise_ug_per_rthz") * 1e-3 * MG,
            gyro_bias_gm_sigma_radps=a("gyro_bias_gm_sigma_dph") * DPH,
            accel_bias_gm_sigma_mps2=a("accel_bias_gm_sigma_mg") * MG,
            bias_gm_time_constant_s=p.number("bias_gm_time_constant_s"),
            gyro_turn_on_sigma_radps=a("gyro_turn_on_sigma_dph") * DPH,
            accel_turn_on_sigma_mps2=a("accel_turn_on_sigma_mg") * MG,
            fork_amplitude_radps=a("fork_amplitude_dps") * D2R,
            fork_frequency_hz=a("fork_frequency_hz"),
            temp_ambient_C=p.number("temp_ambient_C"),
            temp_rise_C=p.number("temp_rise_C"),
            temp_time_constant_s=p.number("temp_time_constant_s"),
            temp_noise_C=p.number("temp_noise_C"),
            sample_rate_hz=p.number("sample_rate_hz"),
            seed=p.integer("seed"),
        ),
    )


def load_motionpak_model(
    path: Path | None = None, overrides: Mapping[str, object] | None = None
) -> MotionPakModel:
    """The simulated sensor's error model of ``path`` (default config/imu_sim.yaml)."""
    return build(load_node(path or config_path(FILE), NODE, SPECS, overrides))
