"""``insgps ins``: free-inertial navigation from an IMU CSV through the full compensation chain.

    insgps ins --imu IMU.csv --initial TRUTH.csv [--start-tow S] [--seconds N] --out sol.csv
               [--config mechanization.yaml] [--channels imu_sampler.yaml]

The initial position, velocity and attitude are the row of TRUTH.csv (trajectory CSV layout) at
its first epoch, or at ``--start-tow`` (that row must exist, to 1 ms). The IMU file (engineering or
volts layout, detected from its header) is low-passed and averaged to 64 Hz, compensated with the
calibration of ``--config`` (default config/mechanization.yaml; volts use ``--channels``, default
config/imu_sampler.yaml), and mechanized in the e frame without aiding. The output is the
trajectory CSV layout at 64 Hz, stamped at the ends of the compensation intervals (GPS time,
delay-corrected). IMU data must start before the initial epoch (the filter needs no warm-up: it
starts in steady state) and be gap-free; a gap or bad line is an error naming file and line.
The printed report compares the last epoch with TRUTH.csv when it covers that time.
"""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path
from typing import Any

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
    import numpy as np

    from insgps_ros.io.errors import DataError
    from insgps_ros.io.trajectory.csv import read_trajectory
    from insgps_ros.nav import strapdown as sd
    from insgps_ros.nav.errors import NavError
    from insgps_ros.nav.gpstime import NS_PER_S, to_week_tow
    from insgps_ros.params import imu_sampler, mechanization

    try:
        cfg = mechanization.load_mechanization(args.config)
        channels, _ = imu_sampler.load_channels(args.channels)
        truth = read_trajectory(args.initial)
        if len(truth) == 0:
            raise DataError(f"{args.initial}: no data rows")
        if args.start_tow is None:
            k = 0
        else:
            tow = (truth.gps_ns % (604_800 * NS_PER_S)) / NS_PER_S
            k = int(np.argmin(np.abs(tow - args.start_tow)))
            if abs(tow[k] - args.start_tow) > 1e-3:
                raise DataError(f"{args.initial}: no row at --start-tow {args.start_tow} s (rows span "
                                f"{tow.min():.3f}..{tow.max():.3f} s)")
        row = {c: float(v[k]) for c, v in truth.values.items()}
        bad = [c for c, v in row.items() if not math.isfinite(v)]
        if bad:
            raise DataError(f"{args.initial}: initial row {k + 1} has no value in {bad}")
        d2r = math.pi / 180.0
        state = sd.state_from_geodetic(
            int(truth.gps_ns[k]), row["lat_deg"] * d2r, row["lon_deg"] * d2r, row["height_m"],
            np.array([row["vel_e_mps"], row["vel_n_mps"], row["vel_u_mps"]]), row["roll_deg"] * d2r,
            row["pitch_deg"] * d2r, row["heading_deg"] * d2r)
        t0 = state.gps_ns
        t_end = None if args.seconds is None else t0 + round(args.seconds * NS_PER_S)
        written, first_imu_ns = _navigate(args, cfg, channels, state, t_end)
    except (DataError, NavError) as err:
        log.error("%s", err)
        return 2
    if first_imu_ns is None or first_imu_ns > t0:
        log.error("%s: IMU data start after the initial epoch %s", args.imu, to_week_tow(t0))
        return 2
    if written is None:
        log.error("%s: no IMU data after the initial epoch", args.imu)
        return 2
    n_rows, last_ns, last_pos = written
    _report(args, truth, n_rows, t0, last_ns, last_pos)
    return 0


def _navigate(args: argparse.Namespace, cfg: Any, channels: Any, state: Any,
              t_end: int | None) -> tuple[tuple[int, int, Any] | None, int | None]:
    """Stream the IMU file through compensation and mechanization, writing rows as they come.

    Returns ((rows, last GPS ns, last pos_e) or None, time of the first IMU sample or None).
    """
    import numpy as np

    from insgps_ros.io.errors import DataError
    from insgps_ros.io.imu.csv import read_imu_csv
    from insgps_ros.io.trajectory.csv import TrajectoryWriter
    from insgps_ros.nav import strapdown as sd
    from insgps_ros.nav.errors import NavError
    from insgps_ros.nav.imu.compensation import ImuCompensator

    t0 = state.gps_ns
    chain = None
    mech = sd.Mechanizer(state, cfg.strapdown)
    period = cfg.design.sample_period_ns
    first_imu_ns = None
    rows = 0
    last = None
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w") as out:
        comments = [f"insgps ins: free-inertial from {args.initial} row at GPS ns {t0}",
                    f"IMU {args.imu}; mechanization {args.config or 'config/mechanization.yaml'}",
                    "time tags: end of each 64 Hz interval, low-pass delay removed"]
        writer = TrajectoryWriter(out, comments=comments)
        for block in read_imu_csv(args.imu):
            if chain is None:
                chain = ImuCompensator(cfg.design, cfg.compensation,
                                        channels if block.units == "volts" else None, cfg.tolerance_ns)
                first_imu_ns = int(block.gps_ns[0])
                if first_imu_ns > t0:
                    return None, first_imu_ns
            off = np.abs(np.diff(block.gps_ns) - period) > cfg.tolerance_ns
            if np.any(off):
                i = int(np.argmax(off)) + 1
                raise DataError(f"{args.imu}:{block.lines[i]}: gap or jitter in the {1e9 / period:g} Hz "
                                f"samples ({(block.gps_ns[i] - block.gps_ns[i - 1]) / period:.3f} periods)")
            try:
                comp = chain.process(int(block.gps_ns[0]), block.samples)
            except NavError as err:
                raise DataError(f"{args.imu}:{block.lines[0]}: {err}") from err
            hist = mech.process(comp.gps_ns_end, comp.omega_ib_b, comp.f_b, comp.dt_ns)
            keep = np.ones(len(hist), bool) if t_end is None else hist.gps_ns <= t_end
            if np.any(keep):
                geo = sd.to_geodetic(hist.pos_e[keep], hist.vel_e[keep], hist.q_e_b[keep])
                deg = 180.0 / np.pi
                for i, ns in enumerate(hist.gps_ns[keep].tolist()):
                    writer.write(ns, {
                        "lat_deg": geo.lat_rad[i] * deg, "lon_deg": geo.lon_rad[i] * deg,
                        "height_m": geo.height_m[i], "vel_e_mps": geo.vel_l[i, 0],
                        "vel_n_mps": geo.vel_l[i, 1],
                        "vel_u_mps": geo.vel_l[i, 2], "roll_deg": geo.roll_rad[i] * deg,
                        "pitch_deg": geo.pitch_rad[i] * deg, "heading_deg": geo.heading_rad[i] * deg})
                rows += int(np.count_nonzero(keep))
                j = int(np.flatnonzero(keep)[-1])
                last = (int(hist.gps_ns[j]), hist.pos_e[j].copy())
            if t_end is not None and len(hist) and hist.gps_ns[-1] > t_end:
                break
    if last is None:
        return None, first_imu_ns
    return (rows, last[0], last[1]), first_imu_ns


def _report(args: argparse.Namespace, truth: Any, n_rows: int, t0: int, last_ns: int, last_pos: Any) -> None:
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
