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
from pathlib import Path

NAME = "imu-calibrate"
HELP = "fit temperature polynomials of gyro drift and accelerometer bias from a static IMU record"
log = logging.getLogger("insgps.imu_calibrate")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--imu", type=Path, required=True, help="static IMU CSV (engineering or volts)")
    parser.add_argument("--lat-deg", type=float, required=True)
    parser.add_argument("--height-m", type=float, required=True)
    parser.add_argument("--roll-deg", type=float, default=0.0)
    parser.add_argument("--pitch-deg", type=float, default=0.0)
    parser.add_argument("--heading-deg", type=float, required=True)
    parser.add_argument("--degree", type=int, default=2, help="polynomial degree (0..5)")
    parser.add_argument("--config", type=Path, default=None,
                        help="mechanization file to start from (default config/mechanization.yaml)")
    parser.add_argument("--channels", type=Path, default=None,
                        help="volts calibration (default config/imu_sampler.yaml)")
    parser.add_argument("--out", type=Path, required=True)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from insgps_ros.io.errors import DataError
    from insgps_ros.io.imu.csv import read_imu_csv
    from insgps_ros.nav.attitude import dcm_l_b_from_euler, yaw_from_heading
    from insgps_ros.nav.errors import NavError
    from insgps_ros.nav.imu.calibration import fit_static
    from insgps_ros.nav.imu.compensation import ACCEL, GYRO, TEMP, LowpassAverager
    from insgps_ros.params import imu_sampler, mechanization

    try:
        base = mechanization.load_params(args.config)
        cfg = mechanization.build(base)
        channels, _ = imu_sampler.load_channels(args.channels)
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
    except (DataError, NavError) as err:
        log.error("%s", err)
        return 2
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
    args.out.write_text(text)
    print(f"insgps imu-calibrate: {result.samples} samples, {result.temp_range_C[0]:.2f}.."
          f"{result.temp_range_C[1]:.2f} °C -> {args.out}")
    return 0
