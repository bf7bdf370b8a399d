"""``insgps gnss``: epoch-wise GNSS-only solution (SPP or DGPS) written in the trajectory CSV layout.

    insgps gnss --remote R --nav N [--master M [--master-position X,Y,Z]] [--mode spp|dgps] --out sol.csv

R and M are RINEX observation files or UBX / RTCM 3 logs, N a RINEX navigation file (its
Klobuchar coefficients are used; config defaults otherwise) or a log with ephemerides. Rows are
the remote antenna: position, velocity from the Doppler (DD Doppler in DGPS mode), attitude
columns empty, then ``solution`` (``dgps``, or ``spp`` where a DGPS epoch fell back to single
point), ``num_sats`` (satellites used) and the sigmas ``sd_north_m,sd_east_m,sd_up_m`` and
``sd_vel_*_mps`` of DESIGN.md's output layout. The master position is
``--master-position`` (ECEF metres) or, without it, the APPROX POSITION XYZ of the master's RINEX
header (or the station position its log reports); a header position is only as good as whoever
wrote it, which the DGPS result inherits. Mode defaults to dgps with a master, spp without.

ECEF coordinates are often negative: ``--master-position -1640159.96,-3667731.32,4938383.89``
works as well as ``--master-position=-1640159.96,...``: the command-line root joins an option and
a following negative number list into the ``=`` form before argparse sees them
(:func:`insgps_ros.cli.join_negative_values`).
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from pathlib import Path

import numpy as np

NAME = "gnss"
HELP = "GNSS-only solution (single point or DGPS with DD-Doppler velocity) to a trajectory CSV"
log = logging.getLogger("insgps.gnss")

def ecef_triplet(text: str) -> tuple[float, float, float]:
    """'X,Y,Z' in metres -> floats (argparse type)."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(
            f"expected X,Y,Z (three comma-separated numbers in metres), got {text!r}")
    try:
        x, y, z = (float(p) for p in parts)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"not a number in {text!r}: {err}") from err
    if not all(math.isfinite(v) for v in (x, y, z)) or not 6.0e6 < math.sqrt(x * x + y * y + z * z) < 7.0e6:
        raise argparse.ArgumentTypeError(f"{text!r} is not an ECEF position near the Earth's surface (m)")
    return x, y, z


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--remote", required=True, type=Path, help="remote (vehicle) observations")
    parser.add_argument("--nav", required=True, type=Path, help="broadcast navigation (GPS ephemerides)")
    parser.add_argument("--master", type=Path, help="master (base) observations, for DGPS")
    parser.add_argument("--master-position", type=ecef_triplet, metavar="X,Y,Z",
                        help="master ECEF position in metres (default: the master file's header position)")
    parser.add_argument("--mode", choices=("spp", "dgps"), help="default: dgps with --master, else spp")
    parser.add_argument("--out", required=True, type=Path, help="output trajectory CSV")
    parser.add_argument("--config", type=Path, help="parameter file (default: config/gnss.yaml)")


def run(args: argparse.Namespace) -> int:
    from insgps_ros.io import gnss_files
    from insgps_ros.io.errors import DataError
    from insgps_ros.io.rinex import read_nav_file
    from insgps_ros.io.trajectory.csv import TrajectoryWriter
    from insgps_ros.nav import earth
    from insgps_ros.nav.errors import NavError
    from insgps_ros.nav.gnss.ephemeris import EphemerisStore
    from insgps_ros.nav.gnss.pipeline import PipelineStats, dgps_solutions, enu_sigmas, spp_solutions
    from insgps_ros.nav.gnss.propagation import KlobucharCoefficients
    from insgps_ros.nav.gnss.types import GnssSystem, ReceiverRole
    from insgps_ros.params.gnss import load_gnss_settings

    mode = args.mode or ("dgps" if args.master else "spp")
    if mode == "dgps" and args.master is None:
        print("insgps gnss: --mode dgps needs --master", file=sys.stderr)
        return 2
    try:
        settings = load_gnss_settings(args.config)
        iono = settings.solver.klobuchar_default
        if gnss_files.sniff_format(args.nav) == "rinex_nav":
            nav = read_nav_file(args.nav)
            ephemerides = nav.ephemerides
            if nav.klobuchar_alpha is not None and nav.klobuchar_beta is not None:
                iono = KlobucharCoefficients(nav.klobuchar_alpha, nav.klobuchar_beta)
            else:
                log.info("%s has no Klobuchar coefficients; using the config defaults", args.nav)
        else:
            ephemerides = gnss_files.load_gps_ephemerides(args.nav)
        store = EphemerisStore(settings.ephemeris, ephemerides)
        if len(store) == 0:
            print(f"insgps gnss: {args.nav}: no usable GPS ephemeris", file=sys.stderr)
            return 1
        systems = (GnssSystem.GPS,)         # what the solvers use
        remote = gnss_files.load_observation_epochs(args.remote, ReceiverRole.REMOTE, "remote", systems)
        stats = PipelineStats()
        comments = [f"insgps gnss --mode {mode}: remote {args.remote}, nav {args.nav}"]
        if mode == "dgps":
            assert args.master is not None
            if args.master_position is not None:
                master_pos = np.array(args.master_position, dtype=np.float64)
                source = "--master-position"
            else:
                header_pos = gnss_files.load_station_position(args.master)
                if header_pos is None or float(np.linalg.norm(header_pos)) < 6.0e6:
                    print(f"insgps gnss: {args.master}: no station position in the header; "
                          "give --master-position X,Y,Z", file=sys.stderr)
                    return 1
                master_pos = np.asarray(header_pos, dtype=np.float64)
                source = f"header of {args.master}"
            comments.append(f"master {args.master} at ECEF {master_pos.round(4).tolist()} m ({source})")
            master = gnss_files.load_observation_epochs(args.master, ReceiverRole.MASTER, "master", systems)
            solutions = dgps_solutions(remote, master, master_pos, store, settings.solver, settings.dd,
                                       iono, stats)
        else:
            solutions = spp_solutions(remote, store, settings.solver, iono, stats)
        sd_cols = ("north_m", "east_m", "up_m", "vel_e_mps", "vel_n_mps", "vel_u_mps")
        rows = 0
        with open(args.out, "w") as out:
            writer = TrajectoryWriter(out, sd_columns=sd_cols, comments=comments, labels=True)
            for sol in solutions:
                lat, lon, h = earth.ecef_to_geodetic(sol.pos_e)
                r_l_e = earth.dcm_e_l(lat, lon).T
                se, sn, su = enu_sigmas(sol.pos_cov_e, sol.pos_e)
                values = {"lat_deg": math.degrees(lat), "lon_deg": math.degrees(lon), "height_m": h}
                sd = {"north_m": sn, "east_m": se, "up_m": su}
                if sol.vel_e is not None:
                    v_l = r_l_e @ sol.vel_e
                    values.update(vel_e_mps=float(v_l[0]), vel_n_mps=float(v_l[1]), vel_u_mps=float(v_l[2]))
                    ve, vn, vu = enu_sigmas(sol.vel_cov_e, sol.pos_e)
                    sd.update(vel_e_mps=ve, vel_n_mps=vn, vel_u_mps=vu)
                writer.write(sol.gps_ns, values, sd, solution=sol.mode, num_sats=sol.n_satellites)
                rows += 1
    except (DataError, NavError, OSError) as err:
        print(f"insgps gnss: {err}", file=sys.stderr)
        return 1
    skipped = ", ".join(f"{k}: {v}" for k, v in sorted(stats.skipped.items())) or "none"
    print(f"insgps gnss: {rows} of {stats.epochs} epochs written to {args.out} "
          f"({dict(stats.solved)}; DGPS fell back to SPP at {stats.fallback_spp}; "
          f"remote epochs without master: {stats.pairing.remote_unpaired}; skipped: {skipped})")
    return 0 if rows else 1
