"""``insgps make-bag``: the files ``insgps process`` takes, as the bag the live graph would record.

    insgps make-bag --remote R --nav N [--master M --master-position X,Y,Z] --imu IMU.csv
                    [--heading H.csv] --out BAG [--storage mcap|sqlite3] [--compress] [--block-samples 64]

Writes every input as the message its node publishes, on the graph's topics
(:mod:`insgps_ros.flows.bag_from_files`); ``insgps replay BAG`` then gives what ``insgps process``
gives on the files. The sample bag of ``bags/`` is made with it.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

NAME = "make-bag"
HELP = "write the files insgps process takes (RINEX/UBX/RTCM, IMU and heading CSV) as a ROS 2 bag"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from insgps_ros.cli.gnss import ecef_triplet

    parser.add_argument("--remote", required=True, type=Path, help="remote (vehicle) GNSS observations")
    parser.add_argument("--nav", required=True, type=Path, help="broadcast navigation")
    parser.add_argument("--master", type=Path, help="master (base) observations")
    parser.add_argument("--master-position", type=ecef_triplet, metavar="X,Y,Z",
                        help="master ECEF position, m (default: the master file's header position)")
    parser.add_argument("--imu", required=True, type=Path, help="IMU CSV (engineering units or volts)")
    parser.add_argument("--heading", type=Path, help="dual-antenna heading CSV")
    parser.add_argument("--out", required=True, type=Path, help="bag folder to create")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    parser.add_argument("--compress", action="store_true", help="zstd-compressed MCAP chunks")
    parser.add_argument("--block-samples", type=int, default=64, help="IMU samples per RawImuBlock")


def run(args: argparse.Namespace) -> int:
    from insgps_ros.flows.bag_from_files import make_bag
    from insgps_ros.io.errors import DataError

    t0 = time.perf_counter()
    if args.master_position is not None and args.master is None:
        print("insgps make-bag: --master-position given without --master", file=sys.stderr)
        return 1
    try:
        made = make_bag(args.out, args.remote, args.nav, args.imu, args.master, args.master_position,
                        args.heading, args.storage, args.block_samples, args.compress)
    except DataError as err:
        print(f"insgps make-bag: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("insgps make-bag: interrupted", file=sys.stderr)
        return 130
    span = (made.end_ns - made.start_ns) / 1e9
    size = sum(f.stat().st_size for f in args.out.iterdir() if f.is_file())
    print(f"insgps make-bag: {args.out}: {sum(made.counts.values())} messages over {span:.0f} s, "
          f"{size / 1e6:.1f} MB in {time.perf_counter() - t0:.1f} s; " + ", ".join(
              f"{t} {n}" for t, n in sorted(made.counts.items())))
    return 0
