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
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from insgps_ros.nav.gnss.types import ObservationEpoch

NAME = "gnss"
NODES = ("gnss",)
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


def llh_triplet(text: str) -> tuple[float, float, float]:
    """'LAT,LON,H' (degrees, degrees, metres above the WGS-84 ellipsoid) -> ECEF metres (argparse type)."""
    from insgps_ros.nav import earth

    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(
            f"expected LAT,LON,H (degrees, degrees, ellipsoidal metres), got {text!r}")
    try:
        lat, lon, h = (float(p) for p in parts)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"not a number in {text!r}: {err}") from err
    if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
        raise argparse.ArgumentTypeError(f"latitude {lat:g} in {text!r} not allowed; -90..90 degrees")
    if not (math.isfinite(lon) and -180.0 <= lon <= 360.0):
        raise argparse.ArgumentTypeError(f"longitude {lon:g} in {text!r} not allowed; -180..360 degrees")
    if not (math.isfinite(h) and -1000.0 <= h <= 20000.0):
        raise argparse.ArgumentTypeError(
            f"height {h:g} in {text!r} not allowed; -1000..20000 m (ellipsoidal)")
    x, y, z = earth.geodetic_to_ecef(math.radians(lat), math.radians(lon), h)
    return float(x), float(y), float(z)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from insgps_ros.cli._helpers import add_time_window, input_file, output_file, text_file

    parser.add_argument("--remote", required=True, type=input_file, help="remote (vehicle) observations")
    parser.add_argument("--nav", required=True, type=input_file, action="append",
                        help="broadcast navigation: RINEX nav or a receiver log; may be given several "
                             "times (one file per system, or mixed)")
    parser.add_argument("--master", type=input_file, help="master (base) observations, for DGPS")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--master-position", type=ecef_triplet, metavar="X,Y,Z",
                       help="master ECEF position in metres (default: the master file's header position)")
    where.add_argument("--master-llh", type=llh_triplet, metavar="LAT,LON,H", dest="master_position",
                       help="master position as latitude, longitude (degrees) and ellipsoidal height (m)")
    parser.add_argument("--mode", choices=("spp", "dgps"), help="default: dgps with --master, else spp")
    add_time_window(parser, "remote epochs")
    parser.add_argument("--out", required=True, type=output_file, help="output trajectory CSV")
    parser.add_argument("--config", type=text_file, help="parameter file (default: config/gnss.yaml)")


def run(args: argparse.Namespace) -> int:
    from insgps_ros.cli._helpers import overrides, time_window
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
    window = time_window(args)
    try:
        settings = load_gnss_settings(args.config, overrides(args, "gnss"))
        result = solve_gnss(settings, args.remote, args.nav, args.master, args.master_position, args.mode,
                            select=None if window.is_open else lambda epochs: window.select(epochs, _time))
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


def _time(epoch: ObservationEpoch) -> int:
    return epoch.gps_ns
