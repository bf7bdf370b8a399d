"""Node ``ekf`` (config/ekf.yaml): the integration filter and its initial alignment.

Filter settings (:mod:`insgps_ros.nav.filter`; defaults explained in nav/filter/config.py) and
the alignment of §3.4 (:mod:`insgps_ros.nav.alignment`). Degrees, mg, ug and deg/h in the file;
SI and radians in the core. The receiver clock is given by its Allan-variance coefficients (h0
white frequency, h-2 random-walk frequency) and becomes the clock states' process noise as
range, q_b = c^2 h0 / 2 and q_d = c^2 2 pi^2 h-2 (Brown & Hwang, clock model).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from insgps_ros.nav.alignment import AlignmentConfig
from insgps_ros.nav.filter.config import SPEED_OF_LIGHT_MPS, FilterConfig
from insgps_ros.params.files import config_path
from insgps_ros.params.realtime import REALTIME_SPECS
from insgps_ros.params.spec import Params, ParamSpec, build_nav, load_node
from insgps_ros.params.units import D2R, STANDARD_GRAVITY_MPS2

NODE = "ekf"
FILE = "ekf.yaml"
G0 = STANDARD_GRAVITY_MPS2


def _f(
    name: str, unit: str, description: str, minimum: float | None = None, maximum: float | None = None
) -> ParamSpec:
    return ParamSpec(name, float, unit, description, minimum, maximum)


FILTER_SPECS: tuple[ParamSpec, ...] = (
    _f("gyro_noise_dps_per_rthz", "deg/s/sqrt(Hz)", "gyro white noise density", 0.0, 10.0),
    _f("accel_noise_ug_per_rthz", "ug/sqrt(Hz)", "accelerometer white noise density", 0.0, 1e5),
    _f("gyro_drift_sigma_dph", "deg/h", "residual gyro drift, Gauss-Markov sigma", 0.0, 1e5),
    _f(
        "gyro_drift_time_constant_s",
        "s",
        "residual gyro drift correlation time (first-order Gauss-Markov; sets the driving noise "
        "2 sigma^2 / tau, i.e. how fast the bias instability moves; ekf.yaml derives it)",
        1.0,
        1e7,
    ),
    _f("accel_bias_sigma_mg", "mg", "residual accelerometer bias, Gauss-Markov sigma", 0.0, 1e3),
    _f("accel_bias_time_constant_s", "s", "residual accelerometer bias correlation time", 1.0, 1e7),
    _f(
        "gyro_scale_factor_sigma_percent",
        "%",
        "gyro scale factor left after calibration, 1 sigma (attitude noise proportional to the rate)",
        0.0,
        10.0,
    ),
    _f(
        "gyro_scale_factor_correlation_deg",
        "deg",
        "angle turned over which the scale-factor noise adds the variance of a constant scale error",
        1.0,
        3600.0,
    ),
    _f("clock_h0_s", "s", "receiver clock white frequency noise h0", 0.0, 1e-15),
    _f("clock_h_minus2_per_s", "1/s", "receiver clock random-walk frequency h-2", 0.0, 1e-15),
    _f("initial_position_sigma_m", "m", "initial position sigma", 1e-3, 1e6),
    _f("initial_velocity_sigma_mps", "m/s", "initial velocity sigma", 1e-4, 1e3),
    _f("initial_tilt_sigma_deg", "deg", "initial roll/pitch sigma", 1e-4, 90.0),
    _f("initial_heading_sigma_deg", "deg", "heading sigma while the heading is unknown", 1e-3, 180.0),
    _f("heading_from_track_sigma_deg", "deg", "sigma of a heading from the GPS track", 1e-3, 180.0),
    _f("moving_tilt_sigma_deg", "deg", "roll/pitch sigma when levelling while moving", 1e-3, 90.0),
    _f("levelling_max_s", "s", "longest part of the first static period used for levelling", 0.1, 1e5),
    _f("initial_clock_sigma_m", "m", "initial receiver clock bias sigma", 1.0, 1e9),
    _f("initial_clock_drift_sigma_mps", "m/s", "initial receiver clock drift sigma", 1e-3, 1e6),
    ParamSpec(
        "lever_arm_m",
        list,
        "m",
        "GPS antenna from the IMU, body x right, y forward, z up",
        length=3,
        minimum=-100.0,
        maximum=100.0,
    ),
    _f("dd_pseudorange_sigma_scale", "", "factor on the DD pseudorange covariance", 0.01, 1000.0),
    _f("dd_range_rate_sigma_scale", "", "factor on the DD range-rate covariance", 0.01, 1000.0),
    _f("pseudorange_sigma_m", "m", "undifferenced pseudorange sigma", 0.01, 1000.0),
    _f("range_rate_sigma_mps", "m/s", "undifferenced range-rate sigma", 1e-4, 100.0),
    _f("heading_sigma_floor_deg", "deg", "smallest dual-antenna heading sigma used", 0.0, 90.0),
    _f("heading_merge_s", "s", "a heading this close to a GPS epoch joins it, rate-corrected", 0.0, 0.5),
    _f("position_sigma_floor_m", "m", "loosely coupled position sigma floor", 0.0, 1000.0),
    _f("velocity_sigma_floor_mps", "m/s", "loosely coupled velocity sigma floor", 0.0, 100.0),
    *(
        _f(f"gate_{k}_sigma", "sigma", f"eq. 5.20 gate for {k.replace('_', ' ')}", 0.5, 1000.0)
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
    ParamSpec(
        "gate_max_rejected_satellites",
        int,
        "",
        "satellites the gate may reject per epoch and type before it rejects the epoch",
        0,
        100,
    ),
    _f("max_propagation_interval_s", "s", "store the covariance at least this often", 0.05, 60.0),
    ParamSpec(
        "rejected_epochs_before_reset",
        int,
        "",
        "consecutive epochs with every row rejected before a reset from GNSS",
        1,
        10000,
    ),
    ParamSpec("gsf_enabled", bool, "", "moving-base heading alignment with the yaw GSF"),
    ParamSpec("gsf_models", int, "", "heading hypotheses of the GSF", 3, 64),
    _f("gsf_converged_sigma_deg", "deg", "GSF heading sigma taken as converged", 0.01, 90.0),
    _f(
        "gsf_reset_margin_sigma",
        "",
        "reset when main and GSF headings differ by this many sigmas",
        0.5,
        100.0,
    ),
    _f("gsf_min_reset_difference_deg", "deg", "and by at least this much", 0.0, 180.0),
    _f("gsf_velocity_sigma_floor_mps", "m/s", "smallest GPS velocity sigma in the GSF", 1e-4, 100.0),
    _f("gsf_tilt_sigma_deg", "deg", "tilt error assumed by the GSF", 0.0, 90.0),
    _f("gsf_min_speed_mps", "m/s", "GSF / GPS-track heading only above this speed", 0.0, 1000.0),
    ParamSpec("second_pass", bool, "", "post-mission: rerun from the start once aligned"),
    _f("splice_min_s", "s", "second pass: join the first pass this long after alignment", 0.0, 1e5),
    ParamSpec("splice_epochs", int, "", "second pass: epochs in a row the two passes must agree", 1, 100000),
    _f("splice_max_mahalanobis", "", "second pass: agreement = 9-state Mahalanobis distance below", 0.0, 1e3),
    _f("second_pass_cache_s", "s", "second pass: the first pass's prepared GNSS epochs kept this long after "
       "its alignment (later ones prepared again)", 0.0, 1e6),
    ParamSpec("smoother", bool, "", "post-mission: Rauch-Tung-Striebel smoother"),
)

ALIGNMENT_SPECS: tuple[ParamSpec, ...] = (
    _f("static_window_s", "s", "window of the static detector", 0.05),
    _f("static_gyro_std_dps", "deg/s", "static if the gyro std in each window is below", 0.0),
    _f("static_accel_std_mps2", "m/s^2", "static if the accel std in each window is below", 0.0),
    _f("static_min_duration_s", "s", "shortest static period used for levelling", 0.0),
    _f("static_max_gps_speed_mps", "m/s", "with GPS velocity: static only below this speed", 0.0),
    _f("heading_min_speed_mps", "m/s", "heading from GPS velocity only above this speed", 0.0),
    _f(
        "gps_velocity_sigma_mps",
        "m/s",
        "GPS horizontal velocity sigma per axis (for the heading sigma it implies)",
        0.0,
    ),
)
# the ekf node (insgps_ros/nodes/ekf.py, insgps_ros/nav/live/filter.py)
LIVE_SPECS: tuple[ParamSpec, ...] = (
    _f(
        "live_max_master_wait_s",
        "s",
        "node: wait this long for a base epoch before going single-receiver",
        0.0,
        60.0,
    ),
    _f("live_hold_s", "s", "node: process an epoch once the IMU data are this far past it", 0.0, 10.0),
    _f("live_history_s", "s", "node: 64 Hz rows kept (initialization, re-initialization)", 10.0, 3600.0),
    _f(
        "live_block_wait_max_s",
        "s",
        "node: the raw IMU blocks are taken in when the filter's next step is due or a GNSS message "
        "arrives, at the latest after this long",
        0.01,
        1.0,
    ),
    _f(
        "live_reinit_wait_s",
        "s",
        "node: from its first raw IMU block, wait this long for a running INS to re-initialize from "
        "(an aligning INS ends the wait)",
        0.0,
        600.0,
    ),
    ParamSpec(
        "live_config_dir",
        str,
        "",
        "node: folder of gnss.yaml, mechanization.yaml, imu_sampler.yaml ('': the shipped config)",
    ),
    ParamSpec("fix_frame_id", str, "", "node: frame of the published NavSatFix (the IMU point)"),
    *REALTIME_SPECS,
)
SPECS: tuple[ParamSpec, ...] = FILTER_SPECS + ALIGNMENT_SPECS + LIVE_SPECS


@dataclass(frozen=True)
class EkfSettings:
    filter: FilterConfig
    moving_tilt_sigma_rad: float
    levelling_max_s: float
    gsf_enabled: bool
    second_pass: bool
    smoother: bool


def build_filter(p: Params) -> EkfSettings:
    cfg = build_nav(
        p,
        lambda: FilterConfig(
            gyro_noise_radps_per_rthz=p.number("gyro_noise_dps_per_rthz") * D2R,
            accel_noise_mps2_per_rthz=p.number("accel_noise_ug_per_rthz") * 1e-6 * G0,
            gyro_drift_sigma_radps=p.number("gyro_drift_sigma_dph") * D2R / 3600.0,
            gyro_drift_time_constant_s=p.number("gyro_drift_time_constant_s"),
            accel_bias_sigma_mps2=p.number("accel_bias_sigma_mg") * 1e-3 * G0,
            accel_bias_time_constant_s=p.number("accel_bias_time_constant_s"),
            gyro_scale_factor_sigma=p.number("gyro_scale_factor_sigma_percent") / 100.0,
            gyro_scale_factor_correlation_rad=p.number("gyro_scale_factor_correlation_deg") * D2R,
            clock_bias_psd_m2ps=SPEED_OF_LIGHT_MPS**2 * p.number("clock_h0_s") / 2.0,
            clock_drift_psd_m2ps3=SPEED_OF_LIGHT_MPS**2 * 2.0 * math.pi**2 * p.number("clock_h_minus2_per_s"),
            initial_position_sigma_m=p.number("initial_position_sigma_m"),
            initial_velocity_sigma_mps=p.number("initial_velocity_sigma_mps"),
            initial_tilt_sigma_rad=p.number("initial_tilt_sigma_deg") * D2R,
            initial_heading_sigma_rad=p.number("initial_heading_sigma_deg") * D2R,
            heading_from_track_sigma_rad=p.number("heading_from_track_sigma_deg") * D2R,
            initial_clock_sigma_m=p.number("initial_clock_sigma_m"),
            initial_clock_drift_sigma_mps=p.number("initial_clock_drift_sigma_mps"),
            lever_arm_b_m=np.array(p.numbers("lever_arm_m")),
            dd_pseudorange_sigma_scale=p.number("dd_pseudorange_sigma_scale"),
            dd_range_rate_sigma_scale=p.number("dd_range_rate_sigma_scale"),
            pseudorange_sigma_m=p.number("pseudorange_sigma_m"),
            range_rate_sigma_mps=p.number("range_rate_sigma_mps"),
            heading_sigma_floor_rad=p.number("heading_sigma_floor_deg") * D2R,
            heading_merge_s=p.number("heading_merge_s"),
            position_sigma_floor_m=p.number("position_sigma_floor_m"),
            velocity_sigma_floor_mps=p.number("velocity_sigma_floor_mps"),
            gate_dd_pseudorange=p.number("gate_dd_pseudorange_sigma"),
            gate_dd_range_rate=p.number("gate_dd_range_rate_sigma"),
            gate_pseudorange=p.number("gate_pseudorange_sigma"),
            gate_range_rate=p.number("gate_range_rate_sigma"),
            gate_heading=p.number("gate_heading_sigma"),
            gate_position=p.number("gate_position_sigma"),
            gate_velocity=p.number("gate_velocity_sigma"),
            gate_max_rejected=p.integer("gate_max_rejected_satellites"),
            max_propagation_interval_s=p.number("max_propagation_interval_s"),
            rejected_epochs_before_reset=p.integer("rejected_epochs_before_reset"),
            gsf_models=p.integer("gsf_models"),
            gsf_converged_sigma_rad=p.number("gsf_converged_sigma_deg") * D2R,
            gsf_reset_margin=p.number("gsf_reset_margin_sigma"),
            gsf_min_reset_difference_rad=p.number("gsf_min_reset_difference_deg") * D2R,
            gsf_velocity_sigma_floor_mps=p.number("gsf_velocity_sigma_floor_mps"),
            gsf_tilt_sigma_rad=p.number("gsf_tilt_sigma_deg") * D2R,
            gsf_min_speed_mps=p.number("gsf_min_speed_mps"),
            splice_min_s=p.number("splice_min_s"),
            splice_epochs=p.integer("splice_epochs"),
            splice_max_mahalanobis=p.number("splice_max_mahalanobis"),
            second_pass_cache_s=p.number("second_pass_cache_s"),
        ),
    )
    return EkfSettings(
        cfg,
        p.number("moving_tilt_sigma_deg") * D2R,
        p.number("levelling_max_s"),
        p.flag("gsf_enabled"),
        p.flag("second_pass"),
        p.flag("smoother"),
    )


def build_alignment(p: Params) -> AlignmentConfig:
    return build_nav(
        p,
        lambda: AlignmentConfig(
            static_window_s=p.number("static_window_s"),
            static_gyro_std_radps=p.number("static_gyro_std_dps") * D2R,
            static_accel_std_mps2=p.number("static_accel_std_mps2"),
            static_min_duration_s=p.number("static_min_duration_s"),
            static_max_gps_speed_mps=p.number("static_max_gps_speed_mps"),
            heading_min_speed_mps=p.number("heading_min_speed_mps"),
            gps_velocity_sigma_mps=p.number("gps_velocity_sigma_mps"),
        ),
    )


def load_params(path: Path | None = None, overrides: Mapping[str, object] | None = None) -> Params:
    """The checked ``ekf`` section of ``path`` (default config/ekf.yaml)."""
    return load_node(path or config_path(FILE), NODE, SPECS, overrides)


def load_ekf_settings(path: Path | None = None, overrides: Mapping[str, object] | None = None) -> EkfSettings:
    """Filter settings of ``path`` (default config/ekf.yaml)."""
    return build_filter(load_params(path, overrides))


def load_alignment(
    path: Path | None = None, overrides: Mapping[str, object] | None = None
) -> AlignmentConfig:
    """Alignment settings of ``path`` (default config/ekf.yaml)."""
    return build_alignment(load_params(path, overrides))
