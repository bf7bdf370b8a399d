"""``insgps imu-calibrate``: fit the temperature polynomials of §3.2.2 from a static IMU record.

    insgps imu-calibrate --imu STATIC.csv --lat-deg 51.08 --height-m 1100 [--roll-deg 0 --pitch-deg 0]
                         --heading-deg 30 [--degree 2] [--config mechanization.yaml]
                         [--channels imu_sampler.yaml] --out NEW_mechanization.yaml

The unit stands still at the given latitude/height in the given attitude (eq. 3.3 angles) while
it warms up. The record is low-passed and averaged as in navigation, the known Earth rate and
gravity are removed (with the scale/misalignment of ``--config``), and gyro drift and
accelerometer bias polynomials of the temperature are fitted by least squares. The output is a
complete mechanization file: ``--config``'s values with the fitted polynomials in place.
"""

from __future__ import annotations

import argparse
import logging
import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from insgps_ros.nav.gnss.types import FloatArray
    from insgps_ros.nav.imu.calibration import CalibrationResult
    from insgps_ros.params.imu_calibrate import CalibrationAcceptance

NAME = "imu-calibrate"
NODES = ("mechanization", "imu_sampler", "imu_calibrate")
HELP = "fit temperature polynomials of gyro drift and accelerometer bias from a static IMU record"
log = logging.getLogger("insgps.imu_calibrate")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from insgps_ros.cli._helpers import height_m, integer, latitude_deg, number, output_file, text_file

    parser.add_argument("--imu", type=text_file, required=True, help="static IMU CSV (engineering or volts)")
    parser.add_argument("--lat-deg", type=latitude_deg, required=True, help="site latitude (deg)")
    parser.add_argument("--height-m", type=height_m, required=True, help="site ellipsoidal height (m)")
    parser.add_argument("--roll-deg", type=number(-180.0, 180.0, unit="deg"), default=0.0)
    parser.add_argument("--pitch-deg", type=number(-90.0, 90.0, unit="deg"), default=0.0)
    parser.add_argument("--heading-deg", type=number(-360.0, 360.0, unit="deg"), required=True)
    parser.add_argument("--degree", type=integer(0, 5), default=2, help="polynomial degree (0..5)")
    parser.add_argument("--config", type=text_file, default=None,
                        help="mechanization file to start from (default config/mechanization.yaml)")
    parser.add_argument("--channels", type=text_file, default=None,
                        help="volts calibration (default config/imu_sampler.yaml)")
    parser.add_argument("--out", type=output_file, required=True, help="the new mechanization file")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from insgps_ros.cli._helpers import overrides
    from insgps_ros.io.atomic import atomic_output
    from insgps_ros.io.errors import DataError
    from insgps_ros.io.imu.csv import read_imu_csv
    from insgps_ros.nav.attitude import dcm_l_b_from_euler, yaw_from_heading
    from insgps_ros.nav.errors import NavError
    from insgps_ros.nav.imu.calibration import fit_static
    from insgps_ros.nav.imu.compensation import ACCEL, GYRO, TEMP, LowpassAverager
    from insgps_ros.params import imu_calibrate, imu_sampler, mechanization

    try:
        base = mechanization.load_params(args.config, overrides(args, "mechanization"))
        cfg = mechanization.build(base)
        channels, _ = imu_sampler.load_channels(args.channels, overrides(args, "imu_sampler"))
        accept = imu_calibrate.load_acceptance(overrides=overrides(args, "imu_calibrate"))
        avg = LowpassAverager(cfg.design, cfg.tolerance_ns)
        parts = []
        units = None
        for block in read_imu_csv(args.imu):
            units = block.units
            try:
                parts.append(avg.process(int(block.gps_ns[0]), block.samples).values)
            except NavError as err:
                raise DataError(f"{args.imu}:{block.lines[0]}: {err}") from err
        if not parts:
            raise DataError(f"{args.imu}: no samples")
        values = np.concatenate(parts)
        if units == "volts":
            values = channels.to_units(values)
        d2r = math.pi / 180.0
        dcm = dcm_l_b_from_euler(args.roll_deg * d2r, args.pitch_deg * d2r,
                                 float(yaw_from_heading(args.heading_deg * d2r)))
        result = fit_static(values[:, TEMP], values[:, GYRO], values[:, ACCEL], dcm, args.lat_deg * d2r,
                            args.height_m, args.degree, cfg.compensation.temp_ref_C,
                            cfg.compensation.gyro_error, cfg.compensation.accel_error)
        problems = refusals(result, values[:, ACCEL], dcm, accept)
    except (DataError, NavError) as err:
        log.error("%s", err)
        return 2
    if problems:
        log.error("%s: no calibration written: %s", args.imu, "; ".join(problems))
        return 1
    header = [
        "Node mechanization: compensation (insgps_ros/nav/imu/compensation.py) and strapdown",
        "(insgps_ros/nav/strapdown.py). ROS 2 params-file format; specs: insgps_ros/params/mechanization.py.",
        f"Temperature polynomials fitted by: insgps imu-calibrate --imu {args.imu} --lat-deg {args.lat_deg}",
        f"  --height-m {args.height_m} --roll-deg {args.roll_deg} --pitch-deg {args.pitch_deg} "
        f"--heading-deg {args.heading_deg} --degree {args.degree} --config {args.config}",
        f"{result.samples} samples at 64 Hz, temperature {result.temp_range_C[0]:.2f}.."
        f"{result.temp_range_C[1]:.2f} °C; fit residual rms gyro "
        + ", ".join(f"{r / d2r * 3600:.1f}" for r in result.gyro_residual_rms_radps) + " deg/h, accel "
        + ", ".join(f"{r / 9.80665e-3:.3f}" for r in result.accel_residual_rms_mps2) + " mg.",
        "Low-pass cut-off: chosen in compensation.py's docstring; scale factors and misalignments come",
        "from a lab calibration (the fit keeps those of --config).",
    ]
    text = mechanization.mechanization_yaml(base, result.compensation, header)
    with atomic_output(args.out) as fh:
        fh.write(text)
    print(f"insgps imu-calibrate: {result.samples} samples, {result.temp_range_C[0]:.2f}.."
          f"{result.temp_range_C[1]:.2f} °C -> {args.out}")
    return 0


def refusals(result: CalibrationResult, f_b: FloatArray, dcm_l_b: FloatArray,
             accept: CalibrationAcceptance) -> list[str]:
    """Why a fit must not become a calibration (config/imu_calibrate.yaml); empty: accepted."""
    import numpy as np

    from insgps_ros.params.units import D2R, MG

    out = []
    gyro_res = result.gyro_residual_rms_radps / D2R * 3600.0
    if np.any(gyro_res > accept.max_gyro_residual_dph):
        out.append(f"gyro fit residual {', '.join(f'{r:.0f}' for r in gyro_res)} deg/h above "
                   f"{accept.max_gyro_residual_dph:g} deg/h: the record is not static")
    accel_res = result.accel_residual_rms_mps2 / MG
    if np.any(accel_res > accept.max_accel_residual_mg):
        out.append(f"accelerometer fit residual {', '.join(f'{r:.2f}' for r in accel_res)} mg above "
                   f"{accept.max_accel_residual_mg:g} mg: the record is not static")
    measured = np.mean(f_b, axis=0)
    expected = dcm_l_b.T @ np.array([0.0, 0.0, 1.0])          # specific force at rest: up, in b
    cos = float(measured @ expected / max(float(np.linalg.norm(measured)), 1e-12))
    angle = math.degrees(math.acos(min(1.0, max(-1.0, cos))))
    if angle > accept.max_gravity_direction_error_deg:
        out.append(f"the record's gravity direction is {angle:.1f} deg from what --roll-deg/--pitch-deg "
                   f"give (allowed {accept.max_gravity_direction_error_deg:g} deg)")
    gyro_bias = np.abs(result.compensation.gyro_drift_poly[:, 0]) / D2R
    if np.any(gyro_bias > accept.max_gyro_bias_dps):
        out.append(f"fitted gyro biases {', '.join(f'{b:.2f}' for b in gyro_bias)} deg/s above "
                   f"{accept.max_gyro_bias_dps:g} deg/s (Table 2.2: < 1.8 deg/s)")
    accel_bias = np.abs(result.compensation.accel_bias_poly[:, 0]) / MG
    if np.any(accel_bias > accept.max_accel_bias_mg):
        out.append(f"fitted accelerometer biases {', '.join(f'{b:.1f}' for b in accel_bias)} mg above "
                   f"{accept.max_accel_bias_mg:g} mg (Table 2.2: < 12.5 mg)")
    return out
