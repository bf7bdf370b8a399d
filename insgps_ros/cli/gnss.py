"""``insgps gnss``: epoch-wise GNSS-only solution (SPP or DGPS) written in the trajectory CSV layout.

    insgps gnss --remote R --nav N [--master M [--master-position X,Y,Z]] [--mode spp|dgps] --out sol.csv

R and M are RINEX observation files or UBX / RTCM 3 logs, N a RINEX navigation file (its
Klobuchar coefficients are used; config defaults otherwise) or a log with ephemerides. Rows are
the remote antenna: position, velocity from the Doppler (DD Doppler in DGPS mode), attitude
columns empty, then ``solution`` (``dgps``, or ``spp`` where a DGPS epoch fell back to single
point), ``num_sats`` (satellites used) and the sigmas ``sd_north_m,sd_east_m,sd_up_m`` and
``sd_vel_*_mps`` of DESIGN.md's output layout (:mod:`insgps_ros.flows.gnss`). The master position is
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
    parser.add_argument("--nav", required=True, type=Path, action="append",
                        help="broadcast navigation: RINEX nav or a receiver log; may be given several "
                             "times (one file per system, or mixed)")
    parser.add_argument("--master", type=Path, help="master (base) observations, for DGPS")
    parser.add_argument("--master-position", type=ecef_triplet, metavar="X,Y,Z",
                        help="master ECEF position in metres (default: the master file's header position)")
    parser.add_argument("--mode", choices=("spp", "dgps"), help="default: dgps with --master, else spp")
    parser.add_argument("--out", required=True, type=Path, help="output trajectory CSV")
    parser.add_argument("--config", type=Path, help="parameter file (default: config/gnss.yaml)")


def run(args: argparse.Namespace) -> int:
    from insgps_ros.flows.gnss import solve_gnss, summary_skipped
    from insgps_ros.io.errors import DataError
    from insgps_ros.io.trajectory.csv import write_trajectory
    from insgps_ros.nav.errors import NavError
    from insgps_ros.params.gnss import load_gnss_settings

    if args.mode == "dgps" and args.master is None:
        print("insgps gnss: --mode dgps needs --master", file=sys.stderr)
        return 2
    if args.master_position is not None and args.master is None:
        print("insgps gnss: --master-position needs --master (the base observations)", file=sys.stderr)
        return 2
    try:
        settings = load_gnss_settings(args.config)
        result = solve_gnss(settings, args.remote, args.nav, args.master, args.master_position, args.mode)
        for warning in result.warnings:
            log.warning("%s", warning)
        write_trajectory(args.out, result.rows, result.comments)
    except (DataError, NavError) as err:
        print(f"insgps gnss: {err}", file=sys.stderr)
        return 1
    stats = result.stats
    solved = ", ".join(f"{mode} {n}" for mode, n in sorted(stats.solved.items()))
    print(f"insgps gnss: {len(result.rows)} of {stats.epochs} epochs written to {args.out} ({solved}; "
          f"DGPS fell back to SPP at {stats.fallback_spp}; remote epochs without master: "
          f"{stats.pairing.remote_unpaired}; skipped: {summary_skipped(stats)})")
    return 0
