"""config/ekf.yaml -> the integration filter's settings (:mod:`insgps_ros.nav.filter`).

Node ``ekf``. Every key is required (a missing key is refused, naming the file and the key): the
file is the one place the numbers live. Degrees, mg, ug and deg/h in the file; SI and radians in
the core. The receiver clock is given by its Allan-variance coefficients (h0 white frequency,
h-2 random-walk frequency) and becomes the clock states' process noise as range,
q_b = c^2 h0 / 2 and q_d = c^2 2 pi^2 h-2 (Brown & Hwang, clock model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.filter.config import SPEED_OF_LIGHT_MPS, FilterConfig
from insgps_ros.params.spec import ConfigError, ParamSpec, default_config, load_params

NODE = "ekf"
D2R = math.pi / 180.0
G0 = 9.80665


def _f(name: str, description: str, minimum: float | None = None, maximum: float | None = None) -> ParamSpec:
    return ParamSpec(name, float, None, description, minimum, maximum)


SPECS: tuple[ParamSpec, ...] = (
    _f("gyro_noise_dps_per_rthz", "gyro white noise density (deg/s/sqrt(Hz))", 0.0, 10.0),
    _f("accel_noise_ug_per_rthz", "accelerometer white noise density (ug/sqrt(Hz))", 0.0, 1e5),
    _f("gyro_drift_sigma_dph", "residual gyro drift, Gauss-Markov sigma (deg/h)", 0.0, 1e5),
    _f("gyro_drift_time_constant_s", "residual gyro drift correlation time (s)", 1.0, 1e7),
    _f("accel_bias_sigma_mg", "residual accelerometer bias, Gauss-Markov sigma (mg)", 0.0, 1e3),
    _f("accel_bias_time_constant_s", "residual accelerometer bias correlation time (s)", 1.0, 1e7),
    _f("clock_h0_s", "receiver clock white frequency noise h0 (s)", 0.0, 1e-15),
    _f("clock_h_minus2_per_s", "receiver clock random-walk frequency h-2 (1/s)", 0.0, 1e-15),
    _f("initial_position_sigma_m", "initial position sigma (m)", 1e-3, 1e6),
    _f("initial_velocity_sigma_mps", "initial velocity sigma (m/s)", 1e-4, 1e3),
    _f("initial_tilt_sigma_deg", "initial roll/pitch sigma (deg)", 1e-4, 90.0),
    _f("initial_heading_sigma_deg", "heading sigma while the heading is unknown (deg)", 1e-3, 180.0),
    _f("heading_from_track_sigma_deg", "sigma of a heading from the GPS track (deg)", 1e-3, 180.0),
    _f("moving_tilt_sigma_deg", "roll/pitch sigma when levelling while moving (deg)", 1e-3, 90.0),
    _f("levelling_max_s", "longest part of the first static period used for levelling (s)", 0.1, 1e5),
    _f("initial_clock_sigma_m", "initial receiver clock bias sigma (m)", 1.0, 1e9),
    _f("initial_clock_drift_sigma_mps", "initial receiver clock drift sigma (m/s)", 1e-3, 1e6),
    ParamSpec(
        "lever_arm_m",
        list,
        None,
        "GPS antenna from the IMU, body x right, y forward, z up (m)",
        length=3,
        minimum=-100.0,
        maximum=100.0,
    ),
    _f("dd_pseudorange_sigma_scale", "factor on the DD pseudorange covariance", 0.01, 1000.0),
    _f("dd_range_rate_sigma_scale", "factor on the DD range-rate covariance", 0.01, 1000.0),
    _f("pseudorange_sigma_m", "undifferenced pseudorange sigma (m)", 0.01, 1000.0),
    _f("range_rate_sigma_mps", "undifferenced range-rate sigma (m/s)", 1e-4, 100.0),
    _f("heading_sigma_floor_deg", "smallest dual-antenna heading sigma used (deg)", 0.0, 90.0),
    _f("position_sigma_floor_m", "loosely coupled position sigma floor (m)", 0.0, 1000.0),
    _f("velocity_sigma_floor_mps", "loosely coupled velocity sigma floor (m/s)", 0.0, 100.0),
    *(
        _f(f"gate_{k}_sigma", f"eq. 5.20 gate for {k.replace('_', ' ')} (sigmas)", 0.5, 1000.0)
        for k in (
            "dd_pseudorange",
            "dd_range_rate",
            "pseudorange",
            "range_rate",
            "heading",
            "position",
            "velocity",
        )
    ),
    _f("max_propagation_interval_s", "store the covariance at least this often (s)", 0.05, 60.0),
    ParamSpec(
        "rejected_epochs_before_reset",
        int,
        None,
        "consecutive epochs with every row rejected before a reset from GNSS",
        1,
        10000,
    ),
    ParamSpec("gsf_enabled", bool, None, "moving-base heading alignment with the yaw GSF"),
    ParamSpec("gsf_models", int, None, "heading hypotheses of the GSF", 3, 64),
    _f("gsf_converged_sigma_deg", "GSF heading sigma taken as converged (deg)", 0.01, 90.0),
    _f("gsf_reset_margin_sigma", "reset when main and GSF headings differ by this many sigmas", 0.5, 100.0),
    _f("gsf_min_reset_difference_deg", "and by at least this much (deg)", 0.0, 180.0),
    _f("gsf_velocity_sigma_floor_mps", "smallest GPS velocity sigma in the GSF (m/s)", 1e-4, 100.0),
    _f("gsf_tilt_sigma_deg", "tilt error assumed by the GSF (deg)", 0.0, 90.0),
    _f("gsf_min_speed_mps", "GSF / GPS-track heading only above this speed (m/s)", 0.0, 1000.0),
    ParamSpec("second_pass", bool, None, "post-mission: rerun from the start once aligned"),
    ParamSpec("smoother", bool, None, "post-mission: Rauch-Tung-Striebel smoother"),
)


@dataclass(frozen=True)
class EkfSettings:
    filter: FilterConfig
    moving_tilt_sigma_rad: float
    levelling_max_s: float
    gsf_enabled: bool
    second_pass: bool
    smoother: bool


def load_ekf_settings(path: Path | None = None, overrides: dict[str, Any] | None = None) -> EkfSettings:
    p_path = path or default_config("ekf.yaml")
    p = load_params(p_path, NODE, SPECS, overrides)
    try:
        cfg = FilterConfig(
            gyro_noise_radps_per_rthz=p["gyro_noise_dps_per_rthz"] * D2R,
            accel_noise_mps2_per_rthz=p["accel_noise_ug_per_rthz"] * 1e-6 * G0,
            gyro_drift_sigma_radps=p["gyro_drift_sigma_dph"] * D2R / 3600.0,
            gyro_drift_time_constant_s=p["gyro_drift_time_constant_s"],
            accel_bias_sigma_mps2=p["accel_bias_sigma_mg"] * 1e-3 * G0,
            accel_bias_time_constant_s=p["accel_bias_time_constant_s"],
            clock_bias_psd_m2ps=SPEED_OF_LIGHT_MPS**2 * p["clock_h0_s"] / 2.0,
            clock_drift_psd_m2ps3=SPEED_OF_LIGHT_MPS**2 * 2.0 * math.pi**2 * p["clock_h_minus2_per_s"],
            initial_position_sigma_m=p["initial_position_sigma_m"],
            initial_velocity_sigma_mps=p["initial_velocity_sigma_mps"],
            initial_tilt_sigma_rad=p["initial_tilt_sigma_deg"] * D2R,
            initial_heading_sigma_rad=p["initial_heading_sigma_deg"] * D2R,
            heading_from_track_sigma_rad=p["heading_from_track_sigma_deg"] * D2R,
            initial_clock_sigma_m=p["initial_clock_sigma_m"],
            initial_clock_drift_sigma_mps=p["initial_clock_drift_sigma_mps"],
            lever_arm_b_m=np.array(p["lever_arm_m"]),
            dd_pseudorange_sigma_scale=p["dd_pseudorange_sigma_scale"],
            dd_range_rate_sigma_scale=p["dd_range_rate_sigma_scale"],
            pseudorange_sigma_m=p["pseudorange_sigma_m"],
            range_rate_sigma_mps=p["range_rate_sigma_mps"],
            heading_sigma_floor_rad=p["heading_sigma_floor_deg"] * D2R,
            position_sigma_floor_m=p["position_sigma_floor_m"],
            velocity_sigma_floor_mps=p["velocity_sigma_floor_mps"],
            gate_dd_pseudorange=p["gate_dd_pseudorange_sigma"],
            gate_dd_range_rate=p["gate_dd_range_rate_sigma"],
            gate_pseudorange=p["gate_pseudorange_sigma"],
            gate_range_rate=p["gate_range_rate_sigma"],
            gate_heading=p["gate_heading_sigma"],
            gate_position=p["gate_position_sigma"],
            gate_velocity=p["gate_velocity_sigma"],
            max_propagation_interval_s=p["max_propagation_interval_s"],
            rejected_epochs_before_reset=p["rejected_epochs_before_reset"],
            gsf_models=p["gsf_models"],
            gsf_converged_sigma_rad=p["gsf_converged_sigma_deg"] * D2R,
            gsf_reset_margin=p["gsf_reset_margin_sigma"],
            gsf_min_reset_difference_rad=p["gsf_min_reset_difference_deg"] * D2R,
            gsf_velocity_sigma_floor_mps=p["gsf_velocity_sigma_floor_mps"],
            gsf_tilt_sigma_rad=p["gsf_tilt_sigma_deg"] * D2R,
            gsf_min_speed_mps=p["gsf_min_speed_mps"],
        )
    except NavError as err:
        raise ConfigError(f"{p_path}: {NODE}: {err}") from err
    return EkfSettings(
        cfg,
        p["moving_tilt_sigma_deg"] * D2R,
        p["levelling_max_s"],
        p["gsf_enabled"],
        p["second_pass"],
        p["smoother"],
    )
