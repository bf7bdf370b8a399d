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
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from insgps_ros.io.trajectory.csv import Trajectory
    from insgps_ros.nav.gnss.types import FloatArray

NAME = "ins"
HELP = "free-inertial navigation from an IMU CSV and an initial state (compensation + e-frame strapdown)"
log = logging.getLogger("insgps.ins")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--imu", type=Path, required=True, help="IMU CSV (engineering units or volts)")
    parser.add_argument("--initial", type=Path, required=True, help="trajectory CSV giving the initial state")
    parser.add_argument("--start-tow", type=float, default=None,
                        help="start at this GPS time of week (s) of the initial file; default its first row")
    parser.add_argument("--seconds", type=float, default=None,
                        help="navigate this long (s); default: to the end")
    parser.add_argument("--out", type=Path, required=True, help="output trajectory CSV (64 Hz)")
    parser.add_argument("--config", type=Path, default=None,
                        help="mechanization parameters: compensation and strapdown "
                             "(default config/mechanization.yaml)")
    parser.add_argument("--channels", type=Path, default=None,
                        help="volts -> units calibration of the unit, node imu_sampler "
                             "(default config/imu_sampler.yaml)")


def run(args: argparse.Namespace) -> int:
    from insgps_ros.flows.ins import InsProgress, free_inertial, initial_state
    from insgps_ros.io.errors import DataError
    from insgps_ros.io.trajectory.csv import open_trajectory, read_trajectory
    from insgps_ros.nav.errors import NavError
    from insgps_ros.nav.gpstime import NS_PER_S
    from insgps_ros.params import imu_sampler, mechanization

    progress = InsProgress()
    try:
        mech = mechanization.load_mechanization(args.config)
        channels, _ = imu_sampler.load_channels(args.channels)
        truth = read_trajectory(args.initial)
        state = initial_state(truth, args.initial, args.start_tow)
        end_ns = None if args.seconds is None else state.gps_ns + round(args.seconds * NS_PER_S)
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
