"""``insgps ins``: free-inertial navigation from an IMU CSV through the full compensation chain.

    insgps ins --imu IMU.csv --initial TRUTH.csv [--start-tow S] [--seconds N] --out sol.csv
               [--config mechanization.yaml] [--channels imu_sampler.yaml]

The initial position, velocity and attitude are the row of TRUTH.csv (trajectory CSV layout) at
its first epoch, or at ``--start-tow`` (interpolated between rows; outside them refused). The IMU
file (engineering or volts layout, detected from its header) is low-passed and averaged to 64 Hz,
compensated with the calibration of ``--config`` (default config/mechanization.yaml; volts use
``--channels``, default config/imu_sampler.yaml), and mechanized in the e frame without aiding
(:mod:`insgps_ros.flows.ins`). The output is the trajectory CSV layout at 64 Hz (``solution``
ins-free, no sigmas), stamped at the ends of the compensation intervals (GPS time,
delay-corrected). IMU data must start before the initial epoch (the filter needs no warm-up: it
starts in steady state) and be gap-free; a gap or bad line is an error naming file and line.
The printed report compares the last epoch with TRUTH.csv when it covers that time.
"""

from __future__ import annotations

import argparse
import logging
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from insgps_ros.io.trajectory.csv import Trajectory
    from insgps_ros.nav.gnss.types import FloatArray

NAME = "ins"
NODES = ("mechanization", "imu_sampler")
HELP = "free-inertial navigation from an IMU CSV and an initial state (compensation + e-frame strapdown)"
log = logging.getLogger("insgps.ins")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from insgps_ros.cli._helpers import add_time_window, number, output_file, text_file

    parser.add_argument("--imu", type=text_file, required=True, help="IMU CSV (engineering units or volts)")
    parser.add_argument("--initial", type=text_file, required=True,
                        help="trajectory CSV giving the initial state")
    add_time_window(parser, "navigation (--start: the initial epoch, interpolated in --initial)")
    parser.add_argument("--start-tow", type=number(0.0, 604800.0, below=True, unit="s of week"), default=None,
                        help="the same as --start with seconds of week")
    parser.add_argument("--seconds", type=number(0.0, above=True, unit="s"), default=None,
                        help="navigate this long (s); default: to the end (or --end)")
    parser.add_argument("--out", type=output_file, required=True, help="output trajectory CSV (64 Hz)")
    parser.add_argument("--config", type=text_file, default=None,
                        help="mechanization parameters: compensation and strapdown "
                             "(default config/mechanization.yaml)")
    parser.add_argument("--channels", type=text_file, default=None,
                        help="volts -> units calibration of the unit, node imu_sampler "
                             "(default config/imu_sampler.yaml)")


def run(args: argparse.Namespace) -> int:
    from insgps_ros.cli._helpers import UsageError, overrides, time_window
    from insgps_ros.flows.ins import InsProgress, free_inertial, initial_state
    from insgps_ros.io.errors import DataError
    from insgps_ros.io.trajectory.csv import open_trajectory, read_trajectory
    from insgps_ros.nav.errors import NavError
    from insgps_ros.nav.gpstime import NS_PER_S, NS_PER_WEEK
    from insgps_ros.params import imu_sampler, mechanization

    window = time_window(args)
    if window.start is not None and args.start_tow is not None:
        raise UsageError("give --start or --start-tow, not both")
    if window.end is not None and args.seconds is not None:
        raise UsageError("give --end or --seconds, not both")
    progress = InsProgress()
    try:
        mech = mechanization.load_mechanization(args.config, overrides(args, "mechanization"))
        channels, _ = imu_sampler.load_channels(args.channels, overrides(args, "imu_sampler"))
        truth = read_trajectory(args.initial)
        first_ns = int(truth.gps_ns[0]) if len(truth) else 0
        start_ns, end_ns = window.bounds(first_ns)
        start_tow = args.start_tow if start_ns is None else (start_ns % NS_PER_WEEK) / NS_PER_S
        state = initial_state(truth, args.initial, start_tow)
        if args.seconds is not None:
            end_ns = state.gps_ns + round(args.seconds * NS_PER_S)
        if end_ns is not None and end_ns <= state.gps_ns:
            raise UsageError(f"--end {window.end} is not after the initial epoch")
        comments = [f"insgps ins: free-inertial from {args.initial} at GPS ns {state.gps_ns}",
                    f"IMU {args.imu}; mechanization {args.config or 'config/mechanization.yaml'}",
                    "time tags: end of each 64 Hz interval, low-pass delay removed"]
        with open_trajectory(args.out, comments) as writer:
            for rows in free_inertial(args.imu, state, mech, channels, end_ns, progress):
                writer.write(rows)
    except (DataError, NavError) as err:
        log.error("%s", err)
        return 2
    assert progress.last_ns is not None and progress.last_pos_e is not None
    if progress.gap is not None:
        log.warning("%s", progress.gap)
    _report(args, truth, progress.rows, state.gps_ns, progress.last_ns, progress.last_pos_e)
    return 0


def _report(args: argparse.Namespace, truth: Trajectory, n_rows: int, t0: int, last_ns: int,
            last_pos: FloatArray) -> None:
    import numpy as np

    from insgps_ros.nav import earth

    span = (last_ns - t0) / 1e9
    print(f"insgps ins: {n_rows} epochs at 64 Hz over {span:.2f} s written to {args.out}")
    inside = truth.gps_ns[0] <= last_ns <= truth.gps_ns[-1]
    if not inside or len(truth) < 2:
        return
    t = (truth.gps_ns - truth.gps_ns[0]) / 1e9
    tq = (last_ns - truth.gps_ns[0]) / 1e9
    lat = np.radians(np.interp(tq, t, truth.values["lat_deg"]))
    lon = np.radians(np.interp(tq, t, truth.values["lon_deg"]))
    h = float(np.interp(tq, t, truth.values["height_m"]))
    ref = earth.geodetic_to_ecef(float(lat), float(lon), h)
    enu = earth.dcm_e_l(float(lat), float(lon)).T @ (last_pos - ref)
    print(f"  at the last epoch vs {args.initial} (interpolated): east {enu[0]:+.3f} m, "
          f"north {enu[1]:+.3f} m, up {enu[2]:+.3f} m")
