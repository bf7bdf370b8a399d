"""``insgps imu-import``: another IMU's log into the engineering IMU CSV layout.

    insgps imu-import --log imu_1730.csv [--tag imu_1730.csv.tag] [--axes x,y,z] [--rate-hz 128]
                      --out imu.csv

Today's format: RTKLIB-tagged ``ax,ay,az [g], gx,gy,gz [deg/s], t [ms]`` logs (the real IMU sets of
``../shared/data/imu_gnss``); column mapping, units, axes, time tags and resampling are described in
:mod:`insgps_ros.io.imu.imports`. The output feeds ``insgps process --imu`` (which adapts to its rate)
and ``insgps ins`` (with the mechanization told the rate, e.g. ``--set mechanization.sample_rate_hz=128
--set mechanization.average_samples=2`` for 64 Hz output). The report says what was skipped, the gaps
(kept as gaps), the IMU clock's rate error, the reception latency, and the mean specific force of the
first second in body axes (at rest about 0, 0, +1 g when z is up).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

NAME = "imu-import"
HELP = "import another IMU's log (RTKLIB-tagged accel/gyro CSV) into the engineering IMU CSV layout"
log = logging.getLogger("insgps.imu_import")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from insgps_ros.cli._helpers import input_file, number, output_file, text_file

    parser.add_argument("--log", type=text_file, required=True, help="ax,ay,az,gx,gy,gz,t log (g, deg/s, ms)")
    parser.add_argument("--tag", type=input_file, default=None,
                        help="its RTKLIB time-tag file (default: LOG.tag)")
    parser.add_argument("--axes", default="x,y,z",
                        help="sensor axes as body x (right), y (forward), z (up), e.g. -y,x,z")
    parser.add_argument("--rate-hz", type=number(1.0, 10000.0, unit="Hz"), default=128.0,
                        help="uniform output rate (default 128)")
    parser.add_argument("--max-interval-s", type=number(0.0, 10.0, above=True, unit="s"), default=0.05,
                        help="a longer interval between samples is a gap (not interpolated)")
    parser.add_argument("--out", type=output_file, required=True, help="engineering IMU CSV to write")


def run(args: argparse.Namespace) -> int:
    from insgps_ros.cli._helpers import UsageError
    from insgps_ros.io.imu.imports import import_accel_gyro_csv, parse_axes
    from insgps_ros.nav.gpstime import NS_PER_S, to_week_tow

    try:
        parse_axes(args.axes)
    except Exception as err:
        raise UsageError(f"--axes: {err}") from err
    tag = args.tag or Path(f"{args.log}.tag")
    if not tag.is_file():
        raise UsageError(f"{tag}: no time-tag file; give --tag (GPS time comes from it)")
    r = import_accel_gyro_csv(args.log, tag, args.out, args.axes, args.rate_hz, args.max_interval_s)
    start, end = to_week_tow(r.start_gps_ns), to_week_tow(r.end_gps_ns)
    span = (r.end_gps_ns - r.start_gps_ns) / NS_PER_S
    print(f"insgps imu-import: {r.rows} of {r.lines} lines -> {r.written} rows at {r.rate_hz:g} Hz, GPS "
          f"{start[0]}:{start[1]:.3f} .. {end[1]:.3f} ({span:.1f} s) -> {args.out}")
    print(f"  input {r.input_rate_hz:.1f} Hz, intervals {r.interval_ms[0]:g}..{r.interval_ms[1]:g} ms; "
          f"IMU clock {r.clock_rate_ppm:+.1f} ppm; latency median {r.latency_ms[0]:.1f} ms, "
          f"max {r.latency_ms[1]:.1f} ms")
    fx, fy, fz = r.first_second_f_g
    print(f"  first second, mean specific force in body axes: {fx:+.3f}, {fy:+.3f}, {fz:+.3f} g")
    for line, reason in r.skipped:
        print(f"  skipped line {line}: {reason}")
    for line, seconds in r.gaps:
        log.warning("%s: gap of %.3f s before line %d (left as a gap)", args.log, seconds, line)
    return 0
